<mujoco model="squat_to_stand">
  <compiler angle="radian"/>

  <option>
    <flag contact="disable" energy="enable"/>
  </option>

  <statistic extent="1.75" center="0 0 0.875"/>

  <visual>
    <global offwidth="1280" offheight="960"/>
  </visual>

  <worldbody>
    <geom name="floor" size="2 2 0.05" type="plane" contype="0" conaffinity="0" rgba="0.85 0.85 0.8 1"/>
    <camera name="side" quat="0.707107 0.707107 0 0" pos="0 -3.2 0.95"/>
    <light name="sun" pos="0 -3 4" dir="0 0.6 -0.8" type="directional"/>
    <body name="com_marker" pos="0 -0.15 1" mocap="true">
      <geom size="0.035" contype="0" conaffinity="0" group="1" rgba="0.9 0.1 0.1 1"/>
    </body>
    <body name="shank_foot">
      <inertial pos="-0.1185 0 0.245793" mass="8.55" diaginertia="0.20946 0.20946 0.20946"/>
      <joint name="mtp" axis="0 1 0" limited="false"/>
      <geom size="0.06 0.260778" pos="-0.0661557 0 0.252247" quat="0.127893 0 0.991788 0" type="capsule" contype="0" conaffinity="0" rgba="0.35 0.55 0.85 1" mass="0"/>
      <geom size="0.03 0.0946935" pos="-0.0946935 0 0.03" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" rgba="0.35 0.55 0.85 1" mass="0"/>
      <body name="thigh" pos="-0.132311 0 0.504494">
        <inertial pos="0 0 0.250598" mass="21.24" diaginertia="0.414058 0.414058 0.414058"/>
        <joint name="knee" axis="0 -1 0" limited="false"/>
        <geom size="0.06 0.212191" pos="0 0 0.212191" quat="0 1 0 0" type="capsule" contype="0" conaffinity="0" rgba="0.3 0.7 0.45 1" mass="0"/>
        <body name="hat" pos="0 0 0.424383">
          <inertial pos="0 0 0.331505" mass="45.21" diaginertia="2.20497 2.20497 2.20497"/>
          <joint name="hip" axis="0 1 0" limited="false"/>
          <geom size="0.09 0.410562" pos="0 0 0.410562" quat="0 1 0 0" type="capsule" contype="0" conaffinity="0" rgba="0.85 0.55 0.3 1" mass="0"/>
          <site name="head_top" size="0.02" pos="0 0 0.821124"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <general name="mtp" joint="mtp" ctrlrange="-1 1" ctrllimited="true" gear="400"/>
    <general name="knee" joint="knee" ctrlrange="-1 1" ctrllimited="true" gear="500"/>
    <general name="hip" joint="hip" ctrlrange="-1 1" ctrllimited="true" gear="500"/>
  </actuator>
</mujoco>
