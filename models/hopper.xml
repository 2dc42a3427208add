<!-- splinerl: planar one-legged hopper for Hopper, written for this project (local
     coordinates). Dimensions follow the standard Gym Hopper robot: torso capsule 0.4 m
     (radius 0.05) centred 1.25 m up, thigh 0.45 m (radius 0.05), leg 0.5 m (radius 0.04),
     foot 0.39 m (radius 0.06, from 0.13 m behind to 0.26 m ahead of the ankle), density
     1000 kg/m^3; thigh and leg joints limited to [-150, 0] degrees, foot to [-45, 45];
     armature 1, damping 1; motors gear 200 with control range [-1, 1]; RK4 at 0.002 s.
     qpos = (rootx, rootz, rooty, thigh, leg, foot); rootz has ref 1.25 so qpos[1] is
     the torso's height. -->
<mujoco model="hopper">
  <compiler angle="degree" inertiafromgeom="true"/>
  <option timestep="0.002" integrator="RK4" gravity="0 0 -9.81"/>
  <default>
    <joint armature="1" damping="1" limited="true"/>
    <geom conaffinity="1" condim="1" contype="1" margin="0.001" friction="0.8 0.1 0.1"
          rgba="0.8 0.6 0.4 1" solimp="0.8 0.8 0.01" solref="0.02 1"/>
    <motor ctrllimited="true" ctrlrange="-1 1"/>
  </default>
  <worldbody>
    <light name="top" pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" pos="0 0 0" size="20 20 0.125" conaffinity="1" condim="3"
          rgba="0.8 0.9 0.8 1"/>
    <body name="torso" pos="0 0 1.25">
      <camera name="track" mode="trackcom" pos="0 -3 0" xyaxes="1 0 0 0 0 1"/>
      <joint name="rootx" type="slide" axis="1 0 0" limited="false" armature="0" damping="0"/>
      <joint name="rootz" type="slide" axis="0 0 1" limited="false" armature="0" damping="0" ref="1.25"/>
      <joint name="rooty" type="hinge" axis="0 1 0" limited="false" armature="0" damping="0"/>
      <geom name="torso" type="capsule" fromto="0 0 0.2 0 0 -0.2" size="0.05" friction="0.9 0.1 0.1"/>
      <body name="thigh" pos="0 0 -0.2">
        <joint name="thigh_joint" type="hinge" axis="0 -1 0" range="-150 0"/>
        <geom name="thigh" type="capsule" fromto="0 0 0 0 0 -0.45" size="0.05"/>
        <body name="leg" pos="0 0 -0.45">
          <joint name="leg_joint" type="hinge" axis="0 -1 0" range="-150 0"/>
          <geom name="leg" type="capsule" fromto="0 0 0 0 0 -0.5" size="0.04"/>
          <body name="foot" pos="0 0 -0.5">
            <joint name="foot_joint" type="hinge" axis="0 -1 0" range="-45 45"/>
            <geom name="foot" type="capsule" fromto="-0.13 0 0 0.26 0 0" size="0.06" friction="2.0 0.1 0.1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="thigh" joint="thigh_joint" gear="200"/>
    <motor name="leg" joint="leg_joint" gear="200"/>
    <motor name="foot" joint="foot_joint" gear="200"/>
  </actuator>
</mujoco>
