<?xml version="1.0"?>
<!--
  HIAB XS 031 hydraulic crane, 2-DOF planar (lift + tilt) version.

  Source of every number: the public MATLAB/Simulink VDC model of this crane,
  petrovicrgoran/HydraulicManipulatorVDC (BSD-style licence):
    initializeConstantGeometricData.m, initializeConstantPositionVectors.m,
    initializeConstantRotationMatrices.m, initializeInertiaProperties.m.
  Conventions:
    * The source's plane is x forward, y up; here x is forward and z is up.
      A source vector (x, y, z) becomes (x, -z, y) here.
    * Both revolute axes are along -y, so that a positive joint angle turns
      x towards z (counter-clockwise when the crane is seen from -y). The
      joint angles are the source's q1, q2: the angle between the cylinder's
      barrel-to-pivot line and the pivot-to-rod-pin line, so the pin-to-pin
      length is sqrt(L^2 + L'^2 + 2 L L' cos q) in closed form.
    * Body frames are the source's link frames: lift boom = {B11} (x towards
      the lift rod pin), tilt boom = {B12} (x towards the tilt rod pin).
    * The telescopic extension is retracted and rigidly part of the tilt boom.
      Its small out-of-plane offsets (35 mm lateral, a 0.24 rad roll about its
      own axis) are dropped, and so are the out-of-plane COM offsets (<10 mm)
      and the products of inertia Ixy, Iyz: the model is exactly planar.
    * The source's 570 kg end-mass object P32 is its test load, not part of the
      paper's crane; the paper's payload is the separate `payload` body, whose
      mass is set at run time (0 kg in the URDF, up to the rated 475 kg).
    * The cylinders are massless two-force members in the plant. Their masses
      are lumped at their pins: each barrel (17.363 kg, B31/B32) at its barrel
      pin and each rod with piston (10.345 kg, B41/B42) at its rod pin. The
      lift barrel pin is on the fixed base, so that mass carries no dynamics.
      The lumped point masses are included in the inertials below (combined
      with the parallel-axis theorem about each body's COM).
    * Parser warnings: none. Finalizing a continuous-time plant, Drake notes
      that it does not enforce the joint limits below. That is expected: the
      limits only document the joints' range (and pick the law-of-cosines
      branch); the cylinders' end stops bound the motion (cylinders.py), and
      plant.py filters that one notice.
-->
<robot name="hiab_xs031">
  <material name="crane_red"><color rgba="0.80 0.12 0.10 1"/></material>
  <material name="steel"><color rgba="0.55 0.57 0.60 1"/></material>
  <material name="dark"><color rgba="0.20 0.20 0.22 1"/></material>

  <link name="base">
    <!-- Pillar Bc1: 307.296 kg, COM (0.1418, 0.1656) in {Bc1}. -->
    <inertial>
      <origin xyz="-0.021392 0 -0.014890"/>
      <mass value="307.29601379"/>
      <inertia ixx="29.30270" ixy="0" ixz="3.89461" iyy="29.78956" iyz="0" izz="5.25917"/>
    </inertial>
    <visual>
      <origin xyz="-0.10 0 0.30"/>
      <geometry><box size="0.30 0.30 1.30"/></geometry>
      <material name="crane_red"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.40"/>
      <geometry><box size="0.80 0.80 0.12"/></geometry>
      <material name="dark"/>
    </visual>
  </link>

  <!-- Lift cylinder barrel pin {Bc1} on the pillar: world (0.185, -0.085) in the source. -->
  <frame name="lift_barrel_pin" link="base" xyz="0.185 0 -0.085" rpy="0 0 0"/>

  <!-- Lift pivot {B11}: L1 = 1.0071227324212 m from {Bc1} along its x axis, which is
       rotated by alpha1 = 1.9515432018109 rad. -->
  <joint name="lift_joint" type="revolute">
    <parent link="base"/>
    <child link="lift_boom"/>
    <origin xyz="-0.189260870 0 0.850000000" rpy="0 -1.9515432018109 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.6" upper="-0.3" effort="1e6" velocity="2"/>
  </joint>

  <link name="lift_boom">
    <!-- Parts B11 (25.527 kg) and Bc2 (54.587 kg), plus the lift rod (10.345 kg)
         at the lift rod pin and the tilt barrel (17.363 kg) at the tilt barrel pin. -->
    <inertial>
      <origin xyz="0.662938 0 0.162136"/>
      <mass value="107.82163889"/>
      <inertia ixx="1.931507" ixy="0" ixz="-3.678761" iyy="19.17421" iyz="0" izz="17.707712"/>
    </inertial>
    <visual>
      <!-- Box from the lift pivot to the tilt pivot (1.600 m at 0.1845 rad). -->
      <origin xyz="0.786422 0 0.146767" rpy="0 -0.184504 0"/>
      <geometry><box size="1.80 0.16 0.22"/></geometry>
      <material name="crane_red"/>
    </visual>
  </link>

  <!-- Lift rod pin {Tc1}: L11 = 0.37610632101293 m along {B11} x. -->
  <frame name="lift_rod_pin" link="lift_boom" xyz="0.37610632101293 0 0" rpy="0 0 0"/>
  <!-- Tilt barrel pin {Bc2}: {Tc1} + (0.098495302558553, 0.01838181329939). -->
  <frame name="tilt_barrel_pin" link="lift_boom" xyz="0.474601624 0 0.018381813" rpy="0 0 0"/>

  <!-- Tilt pivot {B12}: L2 = 1.132185817991 m from {Bc2} along its x axis, which is
       rotated by alpha2 = 0.24548563270531 rad from {B11}. -->
  <joint name="tilt_joint" type="revolute">
    <parent link="lift_boom"/>
    <child link="tilt_boom"/>
    <origin xyz="1.572843853 0 0.293534018" rpy="0 -0.24548563270531 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.8" upper="0.2" effort="1e6" velocity="2"/>
  </joint>

  <link name="tilt_boom">
    <!-- Part B12 (33.929 kg), retracted extension P22 (9.261 kg) and B52 (6.731 kg),
         plus the tilt rod (10.345 kg) at the tilt rod pin. -->
    <inertial>
      <origin xyz="0.619518 0 0.296835"/>
      <mass value="60.2656547"/>
      <inertia ixx="3.294909" ixy="0" ixz="-4.894034" iyy="13.563995" iyz="0" izz="10.399559"/>
    </inertial>
    <visual>
      <!-- Box from the tilt pivot to the tool point (2.005 m at 0.3650 rad). -->
      <origin xyz="0.936654 0 0.357921" rpy="0 -0.365004 0"/>
      <geometry><box size="2.10 0.14 0.18"/></geometry>
      <material name="crane_red"/>
    </visual>
    <visual>
      <origin xyz="1.60 0 0.61" rpy="0 -0.365004 0"/>
      <geometry><box size="0.75 0.10 0.12"/></geometry>
      <material name="steel"/>
    </visual>
  </link>

  <!-- Tilt rod pin {Tc2}: L21 = 0.30901132665325 m along {B12} x. -->
  <frame name="tilt_rod_pin" link="tilt_boom" xyz="0.30901132665325 0 0" rpy="0 0 0"/>
  <!-- Tool centre point D22, extension retracted: {Tc2} -> P22 -> P22p (0.041 m)
       -> P32 (lc3 = 1.2 m) -> D22. At the source's zero pose it is at (3.407, 1.104) m. -->
  <frame name="tool_point" link="tilt_boom" xyz="1.873308 0 0.715841" rpy="0 0 0"/>

  <joint name="payload_weld" type="fixed">
    <parent link="tilt_boom"/>
    <child link="payload"/>
    <origin xyz="1.873308 0 0.715841"/>
  </joint>

  <link name="payload">
    <!-- A point mass at the tool point; its mass is set at run time. -->
    <inertial>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.25"/>
      <geometry><box size="0.30 0.30 0.30"/></geometry>
      <material name="dark"/>
    </visual>
  </link>
</robot>
