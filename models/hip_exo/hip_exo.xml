<!--
  Hip exoskeleton (device alone): waist frame, two AK80-9 hip actuators, thigh bars with cuffs,
  three MPU-9250 IMUs (both thighs, lower torso). Total mass 6.8 kg.
  Derivation of every number: models/hip_exo/README.md.
  Joint convention: hip flexion positive for both legs (axis 0 -1 0 with x forward, z up).
-->
<mujoco model="hip_exo">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast"/>

  <default>
    <default class="hip_exo">
      <default class="visual">
        <geom group="2" type="box" contype="0" conaffinity="0" density="0" rgba="0.2 0.2 0.22 1"/>
      </default>
      <default class="collision">
        <geom group="3" contype="0" conaffinity="0" density="0"/>
      </default>
      <!-- AK80-9 at the output: reflected rotor inertia 1118 g cm^2 x 9^2, back-drive 0.51 N m. -->
      <default class="ak80_9">
        <joint type="hinge" axis="0 -1 0" armature="0.0090558" frictionloss="0.51" damping="0.02"
               range="-0.5236 2.0944"/>
        <motor ctrlrange="-18 18" forcerange="-18 18"/>
      </default>
      <!-- MPU-9250 full-scale ranges: +-16 g and +-2000 deg/s. -->
      <default class="mpu9250">
        <site type="box" size="0.013 0.013 0.004" group="2" rgba="0.1 0.5 0.9 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="waist" childclass="hip_exo">
      <!-- Waist harness, controller housing, batteries and both motor stators: 4.2 kg. -->
      <inertial pos="-0.08 0 0.08" mass="4.2" diaginertia="0.09 0.05 0.11"/>
      <geom class="visual" name="waist_belt" size="0.03 0.19 0.05" pos="-0.05 0 0.06"/>
      <geom class="visual" name="housing" size="0.04 0.10 0.08" pos="-0.13 0 0.10"/>
      <geom class="visual" name="stator_left" type="cylinder" size="0.049 0.02" pos="0 0.19 0" euler="1.5708 0 0"/>
      <geom class="visual" name="stator_right" type="cylinder" size="0.049 0.02" pos="0 -0.19 0" euler="1.5708 0 0"/>
      <!-- IMUs sit on curved surfaces: a few degrees of roll/yaw against the segment axes. -->
      <site class="mpu9250" name="imu_torso" pos="-0.17 0 0.12" euler="0.03 0.05 0.06"/>

      <body name="thigh_left" pos="0 0.19 0">
        <!-- Output flange, bar and cuff: 1.3 kg, COM 0.0689 m below the axis; with the
             armature, inertia about the motor axis = 0.0156 kg m^2 and m g l = 0.879 N m. -->
        <inertial pos="0 0 -0.06892496" mass="1.3" diaginertia="0.0004 0.00036836 0.0001"/>
        <joint class="ak80_9" name="hip_left"/>
        <geom class="visual" name="bar_left" size="0.012 0.008 0.14" pos="0 0.01 -0.14"/>
        <geom class="visual" name="cuff_left" type="cylinder" size="0.07 0.04" pos="0 -0.05 -0.25" rgba="0.35 0.35 0.4 1"/>
        <site name="cuff_left" pos="0 -0.05 -0.25" size="0.01" group="4"/>
        <site class="mpu9250" name="imu_thigh_left" pos="0.02 0.02 -0.15" euler="0.06 0 0.08"/>
      </body>

      <body name="thigh_right" pos="0 -0.19 0">
        <inertial pos="0 0 -0.06892496" mass="1.3" diaginertia="0.0004 0.00036836 0.0001"/>
        <joint class="ak80_9" name="hip_right"/>
        <geom class="visual" name="bar_right" size="0.012 0.008 0.14" pos="0 -0.01 -0.14"/>
        <geom class="visual" name="cuff_right" type="cylinder" size="0.07 0.04" pos="0 0.05 -0.25" rgba="0.35 0.35 0.4 1"/>
        <site name="cuff_right" pos="0 0.05 -0.25" size="0.01" group="4"/>
        <site class="mpu9250" name="imu_thigh_right" pos="0.02 -0.02 -0.15" euler="-0.06 0 -0.08"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor class="ak80_9" name="hip_left" joint="hip_left"/>
    <motor class="ak80_9" name="hip_right" joint="hip_right"/>
  </actuator>

  <sensor>
    <accelerometer name="imu_thigh_left_accel" site="imu_thigh_left" cutoff="156.9064"/>
    <gyro name="imu_thigh_left_gyro" site="imu_thigh_left" cutoff="34.906585"/>
    <accelerometer name="imu_thigh_right_accel" site="imu_thigh_right" cutoff="156.9064"/>
    <gyro name="imu_thigh_right_gyro" site="imu_thigh_right" cutoff="34.906585"/>
    <accelerometer name="imu_torso_accel" site="imu_torso" cutoff="156.9064"/>
    <gyro name="imu_torso_gyro" site="imu_torso" cutoff="34.906585"/>
    <jointpos name="hip_left_pos" joint="hip_left"/>
    <jointpos name="hip_right_pos" joint="hip_right"/>
    <jointvel name="hip_left_vel" joint="hip_left"/>
    <jointvel name="hip_right_vel" joint="hip_right"/>
    <actuatorfrc name="hip_left_torque" actuator="hip_left"/>
    <actuatorfrc name="hip_right_torque" actuator="hip_right"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0 0"/>
  </keyframe>
</mujoco>
