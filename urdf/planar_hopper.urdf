<?xml version="1.0"?>
<!--
  pinhop planar hopper: the robot of Table I of the paper (one-legged hopper, sagittal plane).

  Conventions
  * The robot moves in the X-Y plane of this file (X forward, Y up): load it with a
    floating planar root joint (pinocchio.JointModelPlanar, i.e. x, y, rotation about Z)
    and gravity along -Y (pinhop.load_robot does both).
  * Each link frame has its x axis along the link: lower_leg from the ankle F to the knee K,
    upper_leg from K to the hip H, body from H upwards. The root joint angle is therefore
    the absolute lower-leg angle theta1, joint "knee" is theta12 = theta2 - theta1 and
    joint "hip" is theta23 = theta3 - theta2 (the paper's relative angles).
  * Centres of mass: F G1 = alpha l1, K G2 = beta l2, H G3 = gamma l3 with
    alpha, beta, gamma fitted to the paper's section 4.1 numbers (see pinhop/calibrate.py).
  * Inertias are about each link's own COM (Table I gives the unit as kg m^2/s: a misprint,
    it is kg m^2). Only izz matters in the plane; ixx, iyy are set to plausible positive
    values so the inertia is physically valid.
  * The foot is massless, so it is not a body: "foot", "toe" and "heel" are zero-mass links
    on fixed joints, which Pinocchio turns into frames of lower_leg. The foot frame is drawn
    perpendicular to the shank (ankle angle 0); in stance pinhop treats the foot as flat on
    the ground. Toe l_F1 = 0.15 m ahead of F, heel l_F2 = 0.05 m behind F.
  * Joint limits and efforts are plausible values for an electric-drive robot of this
    size; the paper gives none. The simulator saturates the knee and hip drives at them:
    the torque available in the driving direction falls linearly from `effort` at rest to
    0 at `velocity` (braking, `effort` at any speed). They are chosen so the paper's runs
    never saturate: the knee peaks at 299 N m (section 4.1) and 391 N m (4.2, the stance
    after a touch-down) at up to 15.2 rad/s, the hip at 73 and 79 N m at up to 12.9 rad/s;
    effort 500 / 150 N m with velocity 30 rad/s leaves a margin of 28 % / 90 % on the
    torque-speed line (measured on the runs of `pinhop run steady` and `transition`).
-->
<robot name="planar_hopper">
  <link name="lower_leg">
    <inertial>
      <origin xyz="0.2869551 0 0" rpy="0 0 0"/>
      <mass value="1.781"/>
      <inertia ixx="0.00138" ixy="0" ixz="0" iyy="0.0138" iyz="0" izz="0.0138"/>
    </inertial>
    <visual>
      <origin xyz="0.171 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.025" length="0.342"/></geometry>
      <material name="lower_leg_color"><color rgba="0.85 0.33 0.10 1"/></material>
    </visual>
  </link>
  <link name="upper_leg">
    <inertial>
      <origin xyz="0.12081608 0 0" rpy="0 0 0"/>
      <mass value="1.373"/>
      <inertia ixx="0.00218" ixy="0" ixz="0" iyy="0.0218" iyz="0" izz="0.0218"/>
    </inertial>
    <visual>
      <origin xyz="0.154 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="0.308"/></geometry>
      <material name="upper_leg_color"><color rgba="0.93 0.69 0.13 1"/></material>
    </visual>
  </link>
  <link name="body">
    <inertial>
      <origin xyz="0.013180806 0 0" rpy="0 0 0"/>
      <mass value="8.507"/>
      <inertia ixx="0.07979" ixy="0" ixz="0" iyy="0.7979" iyz="0" izz="0.7979"/>
    </inertial>
    <visual>
      <origin xyz="0.333 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.06" length="0.666"/></geometry>
      <material name="body_color"><color rgba="0.00 0.45 0.74 1"/></material>
    </visual>
  </link>
  <joint name="knee" type="revolute">
    <parent link="lower_leg"/>
    <child link="upper_leg"/>
    <origin xyz="0.342 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.1745329252" upper="2.7925268032" effort="500" velocity="30"/>
  </joint>
  <joint name="hip" type="revolute">
    <parent link="upper_leg"/>
    <child link="body"/>
    <origin xyz="0.308 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6179938780" upper="1.5707963268" effort="150" velocity="30"/>
  </joint>
  <link name="foot">
    <visual>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <geometry><box size="0.2 0.02 0.06"/></geometry>
      <material name="foot_color"><color rgba="0.2 0.2 0.2 1"/></material>
    </visual>
  </link>
  <joint name="foot_joint" type="fixed">
    <parent link="lower_leg"/>
    <child link="foot"/>
    <origin xyz="0 0 0" rpy="0 0 -1.5707963267948966"/>
  </joint>
  <link name="toe"/>
  <joint name="toe_joint" type="fixed">
    <parent link="foot"/>
    <child link="toe"/>
    <origin xyz="0.15 0 0" rpy="0 0 0"/>
  </joint>
  <link name="heel"/>
  <joint name="heel_joint" type="fixed">
    <parent link="foot"/>
    <child link="heel"/>
    <origin xyz="-0.05 0 0" rpy="0 0 0"/>
  </joint>
  <link name="body_top"/>
  <joint name="body_top_joint" type="fixed">
    <parent link="body"/>
    <child link="body_top"/>
    <origin xyz="0.666 0 0" rpy="0 0 0"/>
  </joint>
</robot>
