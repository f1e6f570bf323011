<!--
  Two UR10s on one base for qpik: robots/ur10.xml attached twice (MuJoCo's <attach>, the
  MjSpec attachment of the file itself: its kinematics to the last digit), prefixed left_
  and right_, their bases 1.2 m apart on the y axis, both facing +x. The tool sites are
  left_tool0 and right_tool0; qpik controls the 12 joints of both arms (the shipped robot's
  chains: see qpik.model.loading.BUILTIN_ROBOTS). The custom numerics of each copy are
  prefixed as its joints are (left_qpik:velocity_limit:shoulder_pan_joint), and read so.
-->
<mujoco model="dual_ur10">
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 -9.81"/>

  <asset>
    <model name="ur10" file="ur10.xml"/>
  </asset>

  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.01" rgba="0.85 0.85 0.85 1"/>
    <geom name="pedestal" type="box" size="0.15 0.8 0.01" pos="0 0 -0.01" rgba="0.5 0.5 0.55 1" contype="0" conaffinity="0"/>
    <frame name="left_mount" pos="0 0.6 0">
      <attach model="ur10" body="base_link" prefix="left_"/>
    </frame>
    <frame name="right_mount" pos="0 -0.6 0">
      <attach model="ur10" body="base_link" prefix="right_"/>
    </frame>
  </worldbody>
</mujoco>
