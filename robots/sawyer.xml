<!--
  Rethink Robotics Sawyer (right arm, 7 joints) for qpik: kinematics only, simple capsule
  geometry.

  Kinematics: the joint origins of RethinkRobotics/sawyer_robot,
  sawyer_description/urdf/sawyer_base.urdf.xacro (Apache-2.0), written as a body tree.
  Each body's euler attribute is the URDF joint origin's rpy with the URDF's own literals
  (3.1416 and 1.570796, not pi and pi/2); eulerseq="XYZ" (fixed axes) is URDF's rpy
  convention. Every joint turns about its local z axis. The world frame of this file is
  right_arm_base_link; the site right_hand is the URDF's right_hand frame. Joint position
  limits from the same URDF; velocity limits [rad/s] in the custom numerics
  "qpik:velocity_limit:<joint>". The pedestal (about 0.91 m to the floor) is drawn, not
  modelled; the head is not part of the chain and is left out.
-->
<mujoco model="sawyer">
  <compiler angle="radian" autolimits="true" eulerseq="XYZ"/>
  <option gravity="0 0 -9.81"/>

  <default>
    <joint axis="0 0 1" damping="0"/>
    <geom type="capsule" contype="0" conaffinity="0" rgba="0.75 0.15 0.15 1" density="1000"/>
    <default class="joint_housing">
      <geom type="cylinder" rgba="0.25 0.25 0.28 1"/>
    </default>
  </default>

  <custom>
    <numeric name="qpik:velocity_limit:right_j0" data="1.74"/>
    <numeric name="qpik:velocity_limit:right_j1" data="1.328"/>
    <numeric name="qpik:velocity_limit:right_j2" data="1.957"/>
    <numeric name="qpik:velocity_limit:right_j3" data="1.957"/>
    <numeric name="qpik:velocity_limit:right_j4" data="3.485"/>
    <numeric name="qpik:velocity_limit:right_j5" data="3.485"/>
    <numeric name="qpik:velocity_limit:right_j6" data="4.545"/>
  </custom>

  <worldbody>
    <body name="right_arm_base_link">
      <geom name="pedestal_geom" class="joint_housing" size="0.12 0.455" pos="0 0 -0.455"/>
      <geom name="base_geom" class="joint_housing" size="0.09 0.04" pos="0 0 0.04"/>
      <body name="right_l0" pos="0 0 0.08">
        <joint name="right_j0" range="-3.0503 3.0503"/>
        <geom name="l0_geom" size="0.07" fromto="0 0 0 0.081 0.05 0.237"/>
        <body name="right_l1" pos="0.081 0.05 0.237" euler="-1.5707963267948966 1.5707963267948966 0">
          <joint name="right_j1" range="-3.8095 2.2736"/>
          <geom name="l1_geom" size="0.065" fromto="0 0 0 0 -0.14 0.1425"/>
          <body name="right_l2" pos="0 -0.14 0.1425" euler="1.5707963267948966 0 0">
            <joint name="right_j2" range="-3.0426 3.0426"/>
            <geom name="l2_geom" size="0.055" fromto="0 0 0 0 -0.042 0.26"/>
            <body name="right_l3" pos="0 -0.042 0.26" euler="-1.5707963267948966 0 0">
              <joint name="right_j3" range="-3.0439 3.0439"/>
              <geom name="l3_geom" size="0.055" fromto="0 0 0 0 -0.125 -0.1265"/>
              <body name="right_l4" pos="0 -0.125 -0.1265" euler="1.5707963267948966 0 0">
                <joint name="right_j4" range="-2.9761 2.9761"/>
                <geom name="l4_geom" size="0.045" fromto="0 0 0 0 0.031 0.275"/>
                <body name="right_l5" pos="0 0.031 0.275" euler="-1.5707963267948966 0 0">
                  <joint name="right_j5" range="-2.9761 2.9761"/>
                  <geom name="l5_geom" size="0.045" fromto="0 0 0 0 -0.11 0.1053"/>
                  <body name="right_l6" pos="0 -0.11 0.1053" euler="-1.5707963267948966 -0.17453 3.1416">
                    <joint name="right_j6" range="-4.7124 4.7124"/>
                    <geom name="l6_geom" class="joint_housing" size="0.04 0.0125" pos="0 0 0.0125"/>
                    <site name="right_hand" pos="0 0 0.0245" euler="0 0 1.570796" size="0.01"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
