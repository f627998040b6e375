<!-- Arena: a stair mill (steps 0.17 m high, 0.28 m deep) under the person, who stays near x = 0. -->
<mujoco model="stairs">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast"/>
  <visual><headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/></visual>
  <default><geom type="box" size="0.14 0.4 0.085" rgba="0.6 0.6 0.62 1" contype="0" conaffinity="0"/></default>
  <worldbody>
    <light name="top" pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="5 5 0.05" pos="0 0 -0.9" rgba="0.85 0.85 0.85 1"/>
    <geom name="step_0" pos="-0.56 0 -0.595" size="0.14 0.4 0.255"/>
    <geom name="step_1" pos="-0.28 0 -0.425" size="0.14 0.4 0.255"/>
    <geom name="step_2" pos="0.00 0 -0.255" size="0.14 0.4 0.255"/>
    <geom name="step_3" pos="0.28 0 -0.085" size="0.14 0.4 0.255"/>
    <geom name="step_4" pos="0.56 0 0.085" size="0.14 0.4 0.255"/>
  </worldbody>
</mujoco>
