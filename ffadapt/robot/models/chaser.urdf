<?xml version="1.0"?>
<!--
  ffadapt paper chaser: base satellite + 7-DOF arm (R-P-R-P-R-P-P) + grasped target.

  Mass properties are the real system's of the paper (§IV, Tables II-VI):
    base     0.8 x Table III: 134.4 kg, I = diag(17.28, 19.2, 21.12) kg m^2 about its centre
             of mass (the planned model, the controller's initial estimate, has Table III's
             168 kg and diag(21.6, 24.0, 26.4) kg m^2, with the centre of mass at the
             geometric centre), centre of mass (0.05, 0, 0.05) m off the geometric centre
             (Table V);
    links    3.3 kg each, I = 0.0056 kg m^2 about each axis (the paper's value, kept as given
             although a slender link of this length would have a larger transverse inertia);
    target   140 kg, I = diag(18, 20, 22) kg m^2 about its centre of mass,
             centre of mass (0.05, 0, -0.05) m off the geometric centre (Table VI); zero in
             the planned model.
  Each of base and target keeps ONE <inertial> with exactly these numbers (Pinocchio and the
  regressor treat each as one rigid body); the shapes below are geometry only.

  Assumptions (the paper does not give them; docs/modelling.md says why):
    * Base and target are thin-walled box shells of 0.805 x 0.719 x 0.625 m: a box
      whose mass sits in its six walls (uniform areal density, the structure panels with the
      equipment mounted on them) has exactly the principal inertias of Tables III and IV
      about its centre for this size (and of 0.8 x Table III for 0.8 x the mass). A solid
      box would need 1.014 x 0.926 x 0.828 m. The centres of mass sit 7 cm off the box
      centres (Tables V, VI): an unevenly loaded wall, not drawn.
    * The arm is mounted on the base's +z face above the base's centre of mass (x = 0.05 m,
      y = 0), on a 5 cm flange (joint 1 at z = 0.3625 m in the base frame): the base turns
      about that axis while the arm follows the circle, and joint 1 takes the turn.
    * Joint-to-joint distances along the arm [m]: 0.22, 0.68, 0.68, 0.56, 0.56, 0.15, then
      0.1 from joint 7 to the tool flange (link "ee"): 2.95 m from mount to flange.
    * Joint axes at zero configuration (arm straight up along the base z axis):
      roll joints 1, 3, 5 about the link's long axis (z); pitch joints 2, 4, 6 about y;
      pitch joint 7 about x, perpendicular to the link and to joint 6 (a two-axis wrist).
    * The target is grasped rigidly on its top face: its geometric centre 0.3625 m beyond the
      flange along the flange z axis (half its 0.625 m height plus a 5 cm gripper gap), turned
      by 1.22 rad about that axis.
    * Limits: joint 1 (the shoulder roll) +-720 deg (two turns of cable wrap: the base turns
      by more than one turn about it per revolution of the circle), roll joints 3 and 5
      +-270 deg, the wrist pitch 7 +-170 deg. The pitch joints 2, 4 and 6 have ranges
      [-1.33, 2.967], [0.15, 2.95] and [-1.72, 2.68] rad: the mid-range, which the practical scenario's
      null-space term steers towards, is the working posture of the default run (a straight
      arm, the mid-range of symmetric limits, is singular). 1.5 rad/s, 50 N m.
  The end-effector link for control is "ee" (massless tool frame on link 7).
  Every link has collision shapes equal to its visuals (ffadapt.collision measures the
  clearance between them). Geometry is primitive shapes only: no meshes are needed.
-->
<robot name="ffadapt_chaser">
  <material name="gold"><color rgba="0.85 0.68 0.25 1.0"/></material>
  <material name="arm"><color rgba="0.80 0.80 0.82 1.0"/></material>
  <material name="joint"><color rgba="0.25 0.25 0.28 1.0"/></material>
  <material name="target"><color rgba="0.55 0.62 0.72 1.0"/></material>  <!-- grey-blue: red is the replay's mark of interpenetrating bodies -->

  <!-- ===================== base satellite ===================== -->
  <link name="base">
    <inertial>
      <!-- centre of mass off the geometric centre by Table V -->
      <origin xyz="0.05 0.0 0.05" rpy="0 0 0"/>
      <mass value="134.4"/>
      <inertia ixx="17.28" ixy="0.0" ixz="0.0" iyy="19.2" iyz="0.0" izz="21.12"/>
    </inertial>
    <visual>
      <!-- thin-walled shell with the inertia of Table III x 0.8 -->
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.805 0.719 0.625"/></geometry>
      <material name="gold"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.805 0.719 0.625"/></geometry>
    </collision>
    <visual>
      <!-- arm mounting flange -->
      <origin xyz="0.05 0 0.3375" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.05"/></geometry>
      <material name="joint"/>
    </visual>
    <collision>
      <origin xyz="0.05 0 0.3375" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.05"/></geometry>
    </collision>
  </link>

  <joint name="joint1" type="revolute">  <!-- roll -->
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0.05 0 0.3625" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-12.566" upper="12.566" velocity="1.5" effort="50"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.11" rpy="0 0 0"/>
      <mass value="3.3"/>
      <inertia ixx="0.0056" ixy="0" ixz="0" iyy="0.0056" iyz="0" izz="0.0056"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.11" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.22"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.11" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.22"/></geometry>
    </collision>
  </link>

  <joint name="joint2" type="revolute">  <!-- pitch (shoulder) -->
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.22" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.33" upper="2.967" velocity="1.5" effort="50"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0 0 0.34" rpy="0 0 0"/>
      <mass value="3.3"/>
      <inertia ixx="0.0056" ixy="0" ixz="0" iyy="0.0056" iyz="0" izz="0.0056"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.062" length="0.13"/></geometry>
      <material name="joint"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.062" length="0.13"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.34" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.68"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.34" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.68"/></geometry>
    </collision>
  </link>

  <joint name="joint3" type="revolute">  <!-- roll -->
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0 0.68" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.712" upper="4.712" velocity="1.5" effort="50"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0 0 0.34" rpy="0 0 0"/>
      <mass value="3.3"/>
      <inertia ixx="0.0056" ixy="0" ixz="0" iyy="0.0056" iyz="0" izz="0.0056"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.34" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.68"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.34" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.68"/></geometry>
    </collision>
  </link>

  <joint name="joint4" type="revolute">  <!-- pitch (elbow) -->
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0 0 0.68" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.15" upper="2.95" velocity="1.5" effort="50"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0 0 0.28" rpy="0 0 0"/>
      <mass value="3.3"/>
      <inertia ixx="0.0056" ixy="0" ixz="0" iyy="0.0056" iyz="0" izz="0.0056"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.057" length="0.12"/></geometry>
      <material name="joint"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.057" length="0.12"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.28" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.56"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.28" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.56"/></geometry>
    </collision>
  </link>

  <joint name="joint5" type="revolute">  <!-- roll -->
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0 0.56" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.712" upper="4.712" velocity="1.5" effort="50"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0 0 0.28" rpy="0 0 0"/>
      <mass value="3.3"/>
      <inertia ixx="0.0056" ixy="0" ixz="0" iyy="0.0056" iyz="0" izz="0.0056"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.28" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.56"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.28" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.56"/></geometry>
    </collision>
  </link>

  <joint name="joint6" type="revolute">  <!-- pitch (wrist) -->
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0.56" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.72" upper="2.68" velocity="1.5" effort="50"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <mass value="3.3"/>
      <inertia ixx="0.0056" ixy="0" ixz="0" iyy="0.0056" iyz="0" izz="0.0056"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.052" length="0.11"/></geometry>
      <material name="joint"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.052" length="0.11"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.15"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.15"/></geometry>
    </collision>
  </link>

  <joint name="joint7" type="revolute">  <!-- pitch (wrist), perpendicular to joint 6 -->
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="0 0 0.15" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.967" upper="2.967" velocity="1.5" effort="50"/>
  </joint>
  <link name="link7">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="3.3"/>
      <inertia ixx="0.0056" ixy="0" ixz="0" iyy="0.0056" iyz="0" izz="0.0056"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.05" length="0.11"/></geometry>
      <material name="joint"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.05" length="0.11"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.1"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.1"/></geometry>
    </collision>
  </link>

  <!-- tool flange: the end-effector frame tracked by the controller (massless) -->
  <joint name="ee_fixed" type="fixed">
    <parent link="link7"/>
    <child link="ee"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
  </joint>
  <link name="ee">
    <visual>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <geometry><box size="0.16 0.16 0.05"/></geometry>
      <material name="joint"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <geometry><box size="0.16 0.16 0.05"/></geometry>
    </collision>
  </link>

  <!-- ===================== grasped target ===================== -->
  <joint name="grasp" type="fixed">
    <parent link="ee"/>
    <child link="target"/>
    <origin xyz="0 0 0.3625" rpy="0 0 1.22"/>
  </joint>
  <link name="target">
    <inertial>
      <!-- centre of mass off the geometric centre by Table VI -->
      <origin xyz="0.05 0.0 -0.05" rpy="0 0 0"/>
      <mass value="140.0"/>
      <inertia ixx="18.0" ixy="0.0" ixz="0.0" iyy="20.0" iyz="0.0" izz="22.0"/>
    </inertial>
    <visual>
      <!-- thin-walled shell with the inertia of Table IV -->
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.805 0.719 0.625"/></geometry>
      <material name="target"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.805 0.719 0.625"/></geometry>
    </collision>
  </link>
</robot>
