<!--
  UR10 (CB series) for qpik: kinematics only, simple capsule geometry.

  Kinematics: Universal Robots' standard DH parameters for the UR10
  (d1 = 0.1273, a2 = -0.612, a3 = -0.5723, d4 = 0.163941, d5 = 0.1157, d6 = 0.0922,
  alpha = [pi/2, 0, 0, pi/2, -pi/2, 0]) as published in ros-industrial/universal_robot
  (ur_description/config/ur10/default_kinematics.yaml, BSD-3-Clause), written as a body tree.
  The world frame of this file is the DH base frame 0 (the controller's "Base"); the body
  base_link is URDF's base_link, turned 180 deg about z from it. The site tool0 is DH frame 6,
  the tool flange. Joint position limits from ur_description/config/ur10/joint_limits.yaml
  (elbow narrowed to +-pi as ROS does); velocity limits [rad/s] in the custom numerics
  "qpik:velocity_limit:<joint>".
-->
<mujoco model="ur10">
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 -9.81"/>

  <default>
    <joint axis="0 1 0" range="-6.283185307179586 6.283185307179586" damping="0"/>
    <geom type="capsule" contype="0" conaffinity="0" rgba="0.7 0.7 0.75 1" density="1000"/>
    <default class="joint_housing">
      <geom type="cylinder" rgba="0.2 0.4 0.7 1"/>
    </default>
  </default>

  <custom>
    <numeric name="qpik:velocity_limit:shoulder_pan_joint" data="2.0944"/>
    <numeric name="qpik:velocity_limit:shoulder_lift_joint" data="2.0944"/>
    <numeric name="qpik:velocity_limit:elbow_joint" data="3.1416"/>
    <numeric name="qpik:velocity_limit:wrist_1_joint" data="3.1416"/>
    <numeric name="qpik:velocity_limit:wrist_2_joint" data="3.1416"/>
    <numeric name="qpik:velocity_limit:wrist_3_joint" data="3.1416"/>
  </custom>

  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.01" rgba="0.85 0.85 0.85 1"/>
    <body name="base_link" quat="0 0 0 -1">
      <geom name="base_geom" class="joint_housing" size="0.08 0.04" pos="0 0 0.04"/>
      <body name="shoulder_link" pos="0 0 0.1273">
        <joint name="shoulder_pan_joint" axis="0 0 1"/>
        <geom name="shoulder_geom" class="joint_housing" size="0.075 0.09" pos="0 0.03 0" quat="1 1 0 0"/>
        <body name="upper_arm_link" pos="0 0.220941 0" quat="0.7071067811865476 0 0.7071067811865476 0">
          <joint name="shoulder_lift_joint"/>
          <geom name="upper_arm_geom" size="0.06" fromto="0 0 0 0 0 0.612"/>
          <body name="forearm_link" pos="0 -0.1719 0.612">
            <joint name="elbow_joint" range="-3.141592653589793 3.141592653589793"/>
            <geom name="elbow_geom" class="joint_housing" size="0.06 0.08" pos="0 0.03 0" quat="1 1 0 0"/>
            <geom name="forearm_geom" size="0.045" fromto="0 0 0 0 0 0.5723"/>
            <body name="wrist_1_link" pos="0 0 0.5723" quat="0.7071067811865476 0 0.7071067811865476 0">
              <joint name="wrist_1_joint"/>
              <geom name="wrist_1_geom" size="0.045" fromto="0 0 0 0 0.1149 0"/>
              <body name="wrist_2_link" pos="0 0.1149 0">
                <joint name="wrist_2_joint" axis="0 0 1"/>
                <geom name="wrist_2_geom" size="0.045" fromto="0 0 0 0 0 0.1157"/>
                <body name="wrist_3_link" pos="0 0 0.1157">
                  <joint name="wrist_3_joint"/>
                  <geom name="wrist_3_geom" class="joint_housing" size="0.045 0.04" pos="0 0.05 0" quat="1 1 0 0"/>
                  <site name="tool0" pos="0 0.0922 0" quat="-0.7071067811865476 0.7071067811865476 0 0" size="0.01"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
