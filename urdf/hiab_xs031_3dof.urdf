<?xml version="1.0"?>
<!--
  HIAB XS 031 hydraulic crane, 3-DOF planar version: lift, tilt and the
  telescopic extension (prismatic) free.

  Source of every number: the public MATLAB/Simulink VDC model of this crane,
  petrovicrgoran/HydraulicManipulatorVDC (BSD-style licence):
    initializeConstantGeometricData.m, initializeConstantPositionVectors.m,
    initializeConstantRotationMatrices.m, initializeInertiaProperties.m,
    initializeLinearActuatorsData.m, initializeValvesData.m,
    InitializeSimulationParameters.m; its tool point in closed form is WrWD22.m.
  Base, lift boom, tilt joint and the lift and tilt pins are those of
  hiab_xs031.urdf (the 2-DOF crane), element for element; see its conventions:
    * Source vectors (x, y, z), x forward and y up, become (x, -z, y) here.
    * Revolute axes along -y; the joint angles are the source's q1, q2.
    * Out-of-plane offsets and the products of inertia Ixy, Iyz are dropped:
      the model is exactly planar.
    * The lift and tilt cylinders are massless two-force members, their
      barrel and rod masses lumped at their pins; the lift barrel sits on the
      fixed base and carries no dynamics.
  The extension (source's third joint, variable xt2 [m]):
    * Source chain: {Tc2} -> P22 (the extension cylinder's barrel pin:
      Tc2_r_Tc2P22, Tc2_Rot_P22) -> P22' (P22_r_P22P22p = 0.041 m along P22 x)
      -> B52 (the rod: P22' + xt2 along P22 x; P22_Rot_B52 = I) -> P32 (the
      rod end: B52_r_B52P32 = lc3 = 1.2 m along x) -> D22 (tool point:
      P32_r_P32D22, P32_Rot_D22 about x only).
    * Tc2_Rot_P22 = Rz(phi) Rx(roll), phi = atan2(0.28497614981675,
      0.95853460763586) = 0.28898154615956 rad, roll = atan2(0.23999977258511,
      0.9707729441837) = 0.24236561677729 rad (both to 1e-14). The extension
      axis is P22's x axis: in the plane, at phi from {B12}'s x axis (the
      line to the tilt rod pin). In the world it points at theta1 + theta2 +
      0.000928646 rad, as WrWD22.m's xt2 terms say: the "tilt link's x axis"
      of the source's theta convention, to within a milliradian.
    * The extension's link frames here are rotated by phi only (pitch -phi
      about y). A source vector v in {P22} or {B52} sits at Rx(roll) v in
      them: its in-plane part is kept exactly and its out-of-plane part
      (P22's 35 mm lateral offset, the tool point's -45 mm) is dropped.
    * P22 is fixed to {Tc2} in the source, so the extension cylinder's
      barrel (9.261 kg, P22) rides with the tilt boom (link
      extension_cylinder, welded); the rod (6.731 kg, B52) moves with xt2
      (link extension). The cylinder lies on its joint's axis, so both keep
      their own inertias (no two-force lumping): pin-to-pin length
      0.041 + xt2 + 1.2 m, piston position = xt2, J_x = 1.
    * The source gives B52's COM as (0, 0, 0.56802906) and its small moment
      about z: a CAD frame whose z is the rod's axis, while its kinematic
      chain runs the rod along x (B52_r_B52P32 = (lc3, 0, 0)). Here the rod's
      axis is x: COM 0.56802906 m along it, moments (CAD z, x, y) about
      (x, y, z). hiab_xs031.urdf's tilt boom lumps the retracted B52 the same
      way (its COM and inertia come out to their printed digits with this
      reading only).
    * The source's 570 kg end-mass object P32 is its test load: the payload
      link, welded to the extension at the tool point, mass 0 (set at run
      time), as in hiab_xs031.urdf.
    * Parser warnings: none. A continuous-time plant does not enforce the
      joint limits; they document the joints' range (the extension's is the
      cylinder's stroke).
-->
<robot name="hiab_xs031_3dof">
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
    <!-- Part B12 (33.92850233 kg, COM (0.60504569, 0.27199376) in {B12}, tensor B12cI),
         plus the tilt rod (10.34519231 kg, B42) at the tilt rod pin; without the
         extension (its own links below). Combined about their COM by the parallel-axis
         theorem (initializeInertiaProperties.m). -->
    <inertial>
      <origin xyz="0.535872958 0 0.208438464"/>
      <mass value="44.27369464"/>
      <inertia ixx="1.774548801" ixy="0" ixz="-3.006213734" iyy="8.690432646" iyz="0" izz="7.009703915"/>
    </inertial>
    <visual>
      <!-- Box from the tilt pivot to the retracted tool point (2.005 m at 0.3650 rad). -->
      <origin xyz="0.936654 0 0.357921" rpy="0 -0.365004 0"/>
      <geometry><box size="2.10 0.14 0.18"/></geometry>
      <material name="crane_red"/>
    </visual>
  </link>

  <!-- Tilt rod pin {Tc2}: L21 = 0.30901132665325 m along {B12} x. -->
  <frame name="tilt_rod_pin" link="tilt_boom" xyz="0.30901132665325 0 0" rpy="0 0 0"/>
  <!-- Extension barrel pin P22: {Tc2} + Tc2_r_Tc2P22 = (L21 - 0.048858374920227,
       0.36587359346146) in {B12} (initializeConstantPositionVectors.m); its 0.035276938723102 m
       out-of-plane offset dropped. -->
  <frame name="extension_barrel_pin" link="tilt_boom" xyz="0.260152952 0 0.365873593" rpy="0 0 0"/>

  <joint name="extension_cylinder_weld" type="fixed">
    <parent link="tilt_boom"/>
    <child link="extension_cylinder"/>
    <origin xyz="0.260152952 0 0.365873593" rpy="0 -0.28898154615956 0"/>
  </joint>

  <link name="extension_cylinder">
    <!-- Barrel P22: 9.26136143 kg, COM (0.62192523, 0, 0) in {P22}, tensor
         P22cI = diag(0.00662754, 1.48387017, 1.48398069), turned by the roll
         (initializeInertiaProperties.m). -->
    <inertial>
      <origin xyz="0.62192523 0 0"/>
      <mass value="9.26136143"/>
      <inertia ixx="0.00662754" ixy="0" ixz="0" iyy="1.483974324" iyz="0" izz="1.483876536"/>
    </inertial>
    <visual>
      <origin xyz="0.65 0 0" rpy="0 1.5707963267949 0"/>
      <geometry><cylinder radius="0.035" length="1.30"/></geometry>
      <material name="steel"/>
    </visual>
  </link>

  <!-- Extension: P22' = P22 + 0.041 m along P22's x axis (P22_r_P22P22p), the axis at
       phi = 0.28898154615956 rad from {B12} x (Tc2_Rot_P22); the joint variable is the
       source's xt2, the rod's run-out from P22'. Stroke 0 .. 1.1 m; velocity limit
       Q_N / A_a = (40 L/min) / 1.9635e-3 m^2 = 0.34 m/s, the valve's nominal flow into the
       bore side; effort p_S A_a = 190 bar * 1.9635e-3 m^2 = 37306 N
       (initializeLinearActuatorsData.m, initializeValvesData.m,
       InitializeSimulationParameters.m). -->
  <joint name="extension_joint" type="prismatic">
    <parent link="tilt_boom"/>
    <child link="extension"/>
    <origin xyz="0.299452871 0 0.377557616" rpy="0 -0.28898154615956 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="1.1" effort="37306" velocity="0.34"/>
  </joint>

  <link name="extension">
    <!-- Rod B52: 6.73059863 kg, COM 0.56802906 m along the rod (source: (0, 0, 0.56802906)
         in its CAD frame), moments 0.00091463 about the rod and 0.91789884, 0.91790043
         across it, turned by the roll (initializeInertiaProperties.m). -->
    <inertial>
      <origin xyz="0.56802906 0 0"/>
      <mass value="6.73059863"/>
      <inertia ixx="0.00091463" ixy="0" ixz="0" iyy="0.917900338" iyz="0" izz="0.917898932"/>
    </inertial>
    <visual>
      <origin xyz="0.80 0 -0.06"/>
      <geometry><box size="1.60 0.10 0.12"/></geometry>
      <material name="steel"/>
    </visual>
  </link>

  <!-- Extension rod pin P32: lc3 = 1.2 m along {B52} x (B52_r_B52P32). -->
  <frame name="extension_rod_pin" link="extension" xyz="1.2 0 0" rpy="0 0 0"/>
  <!-- Tool centre point D22: P32 + P32_r_P32D22 = (1.2 + 0.40499744871392,
       -0.13130517281345, -0.013385243295654) in {B52}, turned by the roll: in-plane
       (1.604997449, -0.124255054); its -0.044507244 m out of plane dropped. At the source's
       zero pose, retracted, it is at (3.407, 1.104) m, hiab_xs031.urdf's tool point. -->
  <frame name="tool_point" link="extension" xyz="1.604997449 0 -0.124255054" rpy="0 0 0"/>

  <joint name="payload_weld" type="fixed">
    <parent link="extension"/>
    <child link="payload"/>
    <origin xyz="1.604997449 0 -0.124255054"/>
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
