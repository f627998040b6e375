<!-- Arena: a level treadmill. The world frame moves with the belt; the person stays near x = 0.
     exotwin.sim.scene composes arena + person (+ exoskeleton) with dm_control.mjcf. -->
<mujoco model="treadmill">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast"/>
  <visual><headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/></visual>
  <worldbody>
    <light name="top" pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="5 5 0.05" rgba="0.85 0.85 0.85 1" contype="0" conaffinity="0"/>
    <geom name="belt" type="box" size="0.9 0.3 0.02" pos="0 0 -0.02" rgba="0.15 0.15 0.15 1" contype="0" conaffinity="0"/>
  </worldbody>
</mujoco>
