<!-- splinerl: four-legged ant for Ant, written for this project. Dimensions follow the
     standard Gym Ant robot: torso sphere of radius 0.25 m starting 0.75 m up on a free
     joint; each leg a 0.28 m hip segment fixed to the torso, a 0.28 m upper leg on a
     vertical hip hinge limited to [-30, 30] degrees and a 0.57 m lower leg on an ankle
     hinge limited to [30, 70] or [-70, -30] degrees (all capsules of radius 0.08, density
     5 kg/m^3); armature 1, damping 1; eight motors gear 150 with control range [-1, 1];
     RK4 at 0.01 s. Only the floor accepts contacts (no self-collision).
     qpos = (x, y, z, qw, qx, qy, qz, hip_1, ankle_1, hip_2, ankle_2, hip_3, ankle_3,
     hip_4, ankle_4); actuators in Gym's order hip_4, ankle_4, hip_1, ankle_1, hip_2,
     ankle_2, hip_3, ankle_3. -->
<mujoco model="ant">
  <compiler angle="degree" inertiafromgeom="true"/>
  <option timestep="0.01" integrator="RK4" gravity="0 0 -9.81"/>
  <default>
    <joint armature="1" damping="1" limited="true"/>
    <geom conaffinity="0" condim="3" contype="1" density="5.0" friction="1 0.5 0.5" margin="0.01"
          rgba="0.8 0.6 0.4 1"/>
    <motor ctrllimited="true" ctrlrange="-1 1"/>
  </default>
  <worldbody>
    <light name="top" pos="0 0 5" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" pos="0 0 0" size="40 40 40" conaffinity="1" condim="3"
          rgba="0.8 0.9 0.8 1"/>
    <body name="torso" pos="0 0 0.75">
      <camera name="track" mode="trackcom" pos="0 -4 2" xyaxes="1 0 0 0 0.5 1"/>
      <freejoint name="root"/>
      <geom name="torso" type="sphere" pos="0 0 0" size="0.25"/>
      <geom name="aux_1" type="capsule" fromto="0 0 0 0.2 0.2 0" size="0.08"/>
      <geom name="aux_2" type="capsule" fromto="0 0 0 -0.2 0.2 0" size="0.08"/>
      <geom name="aux_3" type="capsule" fromto="0 0 0 -0.2 -0.2 0" size="0.08"/>
      <geom name="aux_4" type="capsule" fromto="0 0 0 0.2 -0.2 0" size="0.08"/>
      <body name="front_left_leg" pos="0.2 0.2 0">
        <joint name="hip_1" type="hinge" axis="0 0 1" range="-30 30"/>
        <geom name="left_leg" type="capsule" fromto="0 0 0 0.2 0.2 0" size="0.08"/>
        <body name="front_left_foot" pos="0.2 0.2 0">
          <joint name="ankle_1" type="hinge" axis="-1 1 0" range="30 70"/>
          <geom name="left_ankle" type="capsule" fromto="0 0 0 0.4 0.4 0" size="0.08"/>
        </body>
      </body>
      <body name="front_right_leg" pos="-0.2 0.2 0">
        <joint name="hip_2" type="hinge" axis="0 0 1" range="-30 30"/>
        <geom name="right_leg" type="capsule" fromto="0 0 0 -0.2 0.2 0" size="0.08"/>
        <body name="front_right_foot" pos="-0.2 0.2 0">
          <joint name="ankle_2" type="hinge" axis="1 1 0" range="-70 -30"/>
          <geom name="right_ankle" type="capsule" fromto="0 0 0 -0.4 0.4 0" size="0.08"/>
        </body>
      </body>
      <body name="back_leg" pos="-0.2 -0.2 0">
        <joint name="hip_3" type="hinge" axis="0 0 1" range="-30 30"/>
        <geom name="back_leg" type="capsule" fromto="0 0 0 -0.2 -0.2 0" size="0.08"/>
        <body name="back_foot" pos="-0.2 -0.2 0">
          <joint name="ankle_3" type="hinge" axis="-1 1 0" range="-70 -30"/>
          <geom name="third_ankle" type="capsule" fromto="0 0 0 -0.4 -0.4 0" size="0.08"/>
        </body>
      </body>
      <body name="right_back_leg" pos="0.2 -0.2 0">
        <joint name="hip_4" type="hinge" axis="0 0 1" range="-30 30"/>
        <geom name="rightback_leg" type="capsule" fromto="0 0 0 0.2 -0.2 0" size="0.08"/>
        <body name="right_back_foot" pos="0.2 -0.2 0">
          <joint name="ankle_4" type="hinge" axis="1 1 0" range="30 70"/>
          <geom name="fourth_ankle" type="capsule" fromto="0 0 0 0.4 -0.4 0" size="0.08"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="hip_4" joint="hip_4" gear="150"/>
    <motor name="ankle_4" joint="ankle_4" gear="150"/>
    <motor name="hip_1" joint="hip_1" gear="150"/>
    <motor name="ankle_1" joint="ankle_1" gear="150"/>
    <motor name="hip_2" joint="hip_2" gear="150"/>
    <motor name="ankle_2" joint="ankle_2" gear="150"/>
    <motor name="hip_3" joint="hip_3" gear="150"/>
    <motor name="ankle_3" joint="ankle_3" gear="150"/>
  </actuator>
</mujoco>
