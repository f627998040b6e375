<!--
  A lower-limb person for the exotwin twin: head-arms-trunk with pelvis, thighs, shanks, feet.
  Nominal subject: body mass 75 kg, height 1.75 m. Segment masses, lengths, centres of mass and
  radii of gyration follow Winter's anthropometric table (models/human/README.md); the Python
  scaler exotwin.sim.scene.scale_human() recomputes every number below for other subjects.
  Root: the pelvis is driven along x, z and pitch by stiff servos that stand for the treadmill
  and the prescribed pelvis path; legs are driven by the person's tracking controller.
  Angles: hip flexion +, knee flexion +, ankle dorsiflexion + (x forward, y left, z up).
-->
<mujoco model="human">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast"/>

  <default>
    <default class="human">
      <geom contype="0" conaffinity="0" density="0" group="2" rgba="0.85 0.7 0.6 1"/>
      <default class="hip"><joint type="hinge" axis="0 -1 0" range="-0.6 2.3" damping="0.5"/></default>
      <default class="knee"><joint type="hinge" axis="0 1 0" range="-0.05 2.5" damping="0.5"/></default>
      <default class="ankle"><joint type="hinge" axis="0 -1 0" range="-0.8 0.6" damping="0.3"/></default>
    </default>
  </default>

  <worldbody>
    <body name="torso" pos="0 0 0.927" childclass="human">
      <!-- Head, arms and trunk: 0.678 M, COM 0.626 of 0.288 H above the hip joint centres. -->
      <inertial pos="0 0 0.3155" mass="50.85" diaginertia="3.1781 3.1781 0.9"/>
      <joint name="pelvis_tx" type="slide" axis="1 0 0" range="-1 1"/>
      <joint name="pelvis_tz" type="slide" axis="0 0 1" range="-1 0.5"/>
      <joint name="pelvis_tilt" type="hinge" axis="0 1 0" range="-1.2 1.2"/>
      <geom name="pelvis" type="capsule" size="0.11" fromto="0 -0.085 0.05 0 0.085 0.05"/>
      <geom name="trunk" type="capsule" size="0.14" fromto="0 0 0.12 0 0 0.45"/>
      <geom name="head" type="sphere" size="0.1" pos="0 0 0.68"/>
      <site name="exo_mount" pos="0 0 0" size="0.01" group="4"/>
      <site name="torso_com" pos="0 0 0.3155" size="0.01" group="4"/>

      <body name="thigh_left" pos="0 0.085 0">
        <inertial pos="0 0 -0.18565" mass="7.5" diaginertia="0.14384 0.14384 0.03"/>
        <joint class="hip" name="hip_left"/>
        <geom name="thigh_left" type="capsule" size="0.065" fromto="0 0 -0.02 0 0 -0.40875"/>
        <site name="strap_left" pos="0 0 -0.25" size="0.01" group="4"/>
        <body name="shank_left" pos="0 0 -0.42875">
          <inertial pos="0 0 -0.18641" mass="3.4875" diaginertia="0.058949 0.058949 0.006"/>
          <joint class="knee" name="knee_left"/>
          <geom name="shank_left" type="capsule" size="0.045" fromto="0 0 -0.02 0 0 -0.4105"/>
          <body name="foot_left" pos="0 0 -0.4305">
            <inertial pos="0.0665 0 -0.04" mass="1.0875" diaginertia="0.017361 0.017361 0.004"/>
            <joint class="ankle" name="ankle_left"/>
            <geom name="foot_left" type="box" size="0.133 0.045 0.025" pos="0.0665 0 -0.043"/>
            <site name="sole_left" pos="0.0665 0 -0.068" size="0.01" group="4"/>
          </body>
        </body>
      </body>

      <body name="thigh_right" pos="0 -0.085 0">
        <inertial pos="0 0 -0.18565" mass="7.5" diaginertia="0.14384 0.14384 0.03"/>
        <joint class="hip" name="hip_right"/>
        <geom name="thigh_right" type="capsule" size="0.065" fromto="0 0 -0.02 0 0 -0.40875"/>
        <site name="strap_right" pos="0 0 -0.25" size="0.01" group="4"/>
        <body name="shank_right" pos="0 0 -0.42875">
          <inertial pos="0 0 -0.18641" mass="3.4875" diaginertia="0.058949 0.058949 0.006"/>
          <joint class="knee" name="knee_right"/>
          <geom name="shank_right" type="capsule" size="0.045" fromto="0 0 -0.02 0 0 -0.4105"/>
          <body name="foot_right" pos="0 0 -0.4305">
            <inertial pos="0.0665 0 -0.04" mass="1.0875" diaginertia="0.017361 0.017361 0.004"/>
            <joint class="ankle" name="ankle_right"/>
            <geom name="foot_right" type="box" size="0.133 0.045 0.025" pos="0.0665 0 -0.043"/>
            <site name="sole_right" pos="0.0665 0 -0.068" size="0.01" group="4"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- Tracking servos: force = kp (u - q) - kd qd with u = q_plan + (kd qd_plan + tau_ff) / kp. -->
  <actuator>
    <general name="pelvis_tx" joint="pelvis_tx" biastype="affine" gainprm="200000" biasprm="0 -200000 -8000"/>
    <general name="pelvis_tz" joint="pelvis_tz" biastype="affine" gainprm="200000" biasprm="0 -200000 -8000"/>
    <general name="pelvis_tilt" joint="pelvis_tilt" biastype="affine" gainprm="20000" biasprm="0 -20000 -800"/>
    <general name="hip_left" joint="hip_left" biastype="affine" gainprm="1500" biasprm="0 -1500 -60"/>
    <general name="hip_right" joint="hip_right" biastype="affine" gainprm="1500" biasprm="0 -1500 -60"/>
    <general name="knee_left" joint="knee_left" biastype="affine" gainprm="1000" biasprm="0 -1000 -30"/>
    <general name="knee_right" joint="knee_right" biastype="affine" gainprm="1000" biasprm="0 -1000 -30"/>
    <general name="ankle_left" joint="ankle_left" biastype="affine" gainprm="600" biasprm="0 -600 -12"/>
    <general name="ankle_right" joint="ankle_right" biastype="affine" gainprm="600" biasprm="0 -600 -12"/>
  </actuator>

  <sensor>
    <jointpos name="hip_left_pos" joint="hip_left"/>
    <jointpos name="hip_right_pos" joint="hip_right"/>
    <jointpos name="knee_left_pos" joint="knee_left"/>
    <jointpos name="knee_right_pos" joint="knee_right"/>
    <jointvel name="hip_left_vel" joint="hip_left"/>
    <jointvel name="hip_right_vel" joint="hip_right"/>
    <jointvel name="knee_left_vel" joint="knee_left"/>
    <jointvel name="knee_right_vel" joint="knee_right"/>
    <actuatorfrc name="hip_left_torque" actuator="hip_left"/>
    <actuatorfrc name="hip_right_torque" actuator="hip_right"/>
    <actuatorfrc name="knee_left_torque" actuator="knee_left"/>
    <actuatorfrc name="knee_right_torque" actuator="knee_right"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0 0 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
