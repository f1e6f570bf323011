<!--
  Franka Emika Panda for qpik: kinematics and limits, simple capsule geometry.

  Kinematics: the same Denavit-Hartenberg parameters as the FR3 (robots/fr3.xml; Franka's
  "Robot and interface specifications"), the same flange and hand TCP (panda_hand_tcp:
  F_T_EE = Rz(-pi/4), 0.1034 m). Limits: positions [rad], the Panda's soft limits from the
  same documentation (q_min soft / q_max soft) as the ranges; velocity [rad/s],
  acceleration [rad/s^2] and jerk [rad/s^3], in the custom numerics
  "qpik:<kind>_limit:<joint>", are libfranka's rate-limiting maxima for the Panda
  (franka/rate_limiting.h: the soft joint velocity, kMaxJointAcceleration, kMaxJointJerk),
  under the documented hard limits (2.3925 / 2.871 rad/s, 8.25 to 22 rad/s^2).
-->
<mujoco model="panda">
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 -9.81"/>

  <default>
    <joint axis="0 0 1" damping="0"/>
    <geom type="capsule" contype="0" conaffinity="0" rgba="0.9 0.9 0.92 1" density="1000"/>
  </default>

  <custom>
    <numeric name="qpik:velocity_limit:panda_joint1" data="2.175"/>
    <numeric name="qpik:velocity_limit:panda_joint2" data="2.175"/>
    <numeric name="qpik:velocity_limit:panda_joint3" data="2.175"/>
    <numeric name="qpik:velocity_limit:panda_joint4" data="2.175"/>
    <numeric name="qpik:velocity_limit:panda_joint5" data="2.61"/>
    <numeric name="qpik:velocity_limit:panda_joint6" data="2.61"/>
    <numeric name="qpik:velocity_limit:panda_joint7" data="2.61"/>
    <numeric name="qpik:acceleration_limit:panda_joint1" data="15"/>
    <numeric name="qpik:acceleration_limit:panda_joint2" data="7.5"/>
    <numeric name="qpik:acceleration_limit:panda_joint3" data="10"/>
    <numeric name="qpik:acceleration_limit:panda_joint4" data="12.5"/>
    <numeric name="qpik:acceleration_limit:panda_joint5" data="15"/>
    <numeric name="qpik:acceleration_limit:panda_joint6" data="20"/>
    <numeric name="qpik:acceleration_limit:panda_joint7" data="20"/>
    <numeric name="qpik:jerk_limit:panda_joint1" data="7500"/>
    <numeric name="qpik:jerk_limit:panda_joint2" data="3750"/>
    <numeric name="qpik:jerk_limit:panda_joint3" data="5000"/>
    <numeric name="qpik:jerk_limit:panda_joint4" data="6250"/>
    <numeric name="qpik:jerk_limit:panda_joint5" data="7500"/>
    <numeric name="qpik:jerk_limit:panda_joint6" data="10000"/>
    <numeric name="qpik:jerk_limit:panda_joint7" data="10000"/>
  </custom>

  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.01" rgba="0.85 0.85 0.85 1"/>
    <body name="panda_link0">
      <geom name="link0_geom" size="0.07" fromto="-0.04 0 0.05 0 0 0.2"/>
      <body name="panda_link1" pos="0 0 0.333">
        <joint name="panda_joint1" range="-2.8973 2.8973"/>
        <geom name="link1_geom" size="0.06" fromto="0 0 -0.13 0 0 0"/>
        <body name="panda_link2" quat="0.7071067811865476 -0.7071067811865476 0 0">
          <joint name="panda_joint2" range="-1.7628 1.7628"/>
          <geom name="link2_geom" size="0.06" fromto="0 0 0 0 -0.2 0"/>
          <body name="panda_link3" pos="0 -0.316 0" quat="0.7071067811865476 0.7071067811865476 0 0">
            <joint name="panda_joint3" range="-2.8973 2.8973"/>
            <geom name="link3_geom" size="0.055" fromto="0 0 -0.1 0.0825 0 0"/>
            <body name="panda_link4" pos="0.0825 0 0" quat="0.7071067811865476 0.7071067811865476 0 0">
              <joint name="panda_joint4" range="-3.0718 -0.0698"/>
              <geom name="link4_geom" size="0.055" fromto="0 0 0 -0.0825 0.1 0"/>
              <body name="panda_link5" pos="-0.0825 0.384 0" quat="0.7071067811865476 -0.7071067811865476 0 0">
                <joint name="panda_joint5" range="-2.8973 2.8973"/>
                <geom name="link5_geom" size="0.05" fromto="0 0 -0.25 0 0 -0.02"/>
                <body name="panda_link6" quat="0.7071067811865476 0.7071067811865476 0 0">
                  <joint name="panda_joint6" range="-0.0175 3.7525"/>
                  <geom name="link6_geom" size="0.045" fromto="0 0 0 0.088 0 0"/>
                  <body name="panda_link7" pos="0.088 0 0" quat="0.7071067811865476 0.7071067811865476 0 0">
                    <joint name="panda_joint7" range="-2.8973 2.8973"/>
                    <geom name="link7_geom" size="0.045" fromto="0 0 -0.03 0 0 0.08"/>
                    <site name="flange" pos="0 0 0.107" size="0.01"/>
                    <geom name="hand_geom" size="0.04" fromto="0.055 -0.055 0.16 -0.055 0.055 0.16"/>
                    <site name="panda_hand_tcp" pos="0 0 0.2104"
                          quat="0.9238795325112867 0 0 -0.3826834323650898" size="0.01"/>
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
