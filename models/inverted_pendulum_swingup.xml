<!-- splinerl: cart-pole for InvertedPendulumSwingup, written for this project.
     Identical to inverted_pendulum.xml except that the pole hinge is unlimited, so the
     pole can hang down and swing through a full turn (as in Roboschool).
     Dimensions, ranges and gear follow the standard Gym InvertedPendulum robot:
     cart capsule 0.2 m long (radius 0.1) on a slider limited to [-1, 1] m, pole capsule
     0.6 m (radius 0.049) on a hinge (unlimited here), densities 1000 kg/m^3,
     joint damping 1, cart motor gear 100 with control range [-3, 3], RK4 at 0.02 s. -->
<mujoco model="inverted_pendulum_swingup">
  <compiler angle="degree" inertiafromgeom="true"/>
  <option timestep="0.02" integrator="RK4" gravity="0 0 -9.81"/>
  <default>
    <joint damping="1" limited="true"/>
    <geom contype="0" conaffinity="0" friction="1 0.1 0.1" rgba="0.7 0.7 0 1"/>
    <motor ctrllimited="true" ctrlrange="-3 3"/>
  </default>
  <worldbody>
    <light name="top" pos="0 0 4" dir="0 0 -1"/>
    <camera name="side" pos="0 -3 0.4" xyaxes="1 0 0 0 0 1"/>
    <geom name="rail" type="capsule" fromto="-1 0 0 1 0 0" size="0.02" rgba="0.3 0.3 0.7 1"/>
    <body name="cart" pos="0 0 0">
      <joint name="slider" type="slide" axis="1 0 0" range="-1 1" margin="0.01"/>
      <geom name="cart" type="capsule" fromto="-0.1 0 0 0.1 0 0" size="0.1"/>
      <body name="pole" pos="0 0 0">
        <joint name="hinge" type="hinge" axis="0 1 0" limited="false"/>
        <geom name="pole" type="capsule" fromto="0 0 0 0.001 0 0.6" size="0.049" rgba="0 0.7 0.7 1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="slide" joint="slider" gear="100"/>
  </actuator>
</mujoco>
