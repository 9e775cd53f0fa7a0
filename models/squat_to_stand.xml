<mujoco model="squat_to_stand">
  <compiler angle="radian"/>

  <option>
    <flag contact="disable" energy="enable"/>
  </option>

  <statistic extent="1.75" center="0 0 0.875"/>

  <visual>
    <global offwidth="1280" offheight="960"/>
    <quality shadowsize="1024"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.45 0.45 0.45"/>
    <rgba haze="0.93 0.95 0.98 1"/>
  </visual>

  <asset>
    <texture type="skybox" colorspace="auto" name="sky" builtin="gradient" rgb1="0.62 0.78 0.95" rgb2="0.97 0.98 1" width="64" height="384"/>
    <texture type="2d" colorspace="auto" name="grid" builtin="checker" mark="edge" rgb1="0.9 0.89 0.86" rgb2="0.9 0.89 0.86" markrgb="0.5 0.5 0.5" width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="8 8" texuniform="true"/>
    <material name="skin" specular="0.2" rgba="0.93 0.74 0.6 1"/>
    <material name="shirt" specular="0.1" rgba="0.22 0.42 0.72 1"/>
    <material name="trousers" specular="0.1" rgba="0.25 0.27 0.35 1"/>
    <material name="shoe" specular="0.3" rgba="0.15 0.15 0.17 1"/>
    <material name="eye" rgba="0.1 0.1 0.12 1"/>
    <material name="support" specular="0" rgba="0.3 0.75 0.4 1"/>
  </asset>

  <worldbody>
    <geom name="floor" size="8 10 1" type="plane" contype="0" conaffinity="0" material="floor"/>
    <geom name="toes" size="0.022 0.0240236" pos="0.0240236 0 0.022" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="shoe"/>
    <geom name="support" size="0.129717 0.27 0.001" pos="-0.0596699 0 0.001" type="box" contype="0" conaffinity="0" mass="0" material="support"/>
    <camera name="side" quat="0.707107 0.707107 0 0" pos="0 -3.2 0.95"/>
    <light name="sun" pos="0 -3 4" dir="0 0.6 -0.8" type="directional"/>
    <body name="com_marker" pos="0 -0.15 1" mocap="true">
      <geom size="0.035" contype="0" conaffinity="0" group="1" rgba="0.9 0.1 0.1 1"/>
    </body>
    <body name="shank_foot">
      <inertial pos="-0.1185 0 0.245793" mass="8.55" diaginertia="0.20946 0.20946 0.20946"/>
      <joint name="mtp" axis="0 1 0" limited="false"/>
      <geom name="shoe" size="0.03 0.0746935" pos="-0.0846935 0 0.03" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="0" mass="0" material="shoe"/>
      <geom name="ankle" size="0.038 0.0237456" pos="-0.118237 0 0.049125" quat="0.950109 0 -0.311919 0" type="capsule" contype="0" conaffinity="0" mass="0" material="shoe"/>
      <geom name="shank" size="0.05 0.218122" pos="-0.132311 0 0.286372" quat="0 1 0 0" type="capsule" contype="0" conaffinity="0" mass="0" material="trousers"/>
      <body name="thigh" pos="-0.132311 0 0.504494">
        <inertial pos="0 0 0.250598" mass="21.24" diaginertia="0.414058 0.414058 0.414058"/>
        <joint name="knee" axis="0 -1 0" limited="false"/>
        <geom name="thigh_geom" size="0.068 0.212191" pos="0 0 0.212191" quat="0 1 0 0" type="capsule" contype="0" conaffinity="0" mass="0" material="trousers"/>
        <body name="hat" pos="0 0 0.424383">
          <inertial pos="0 0 0.331505" mass="45.21" diaginertia="2.20497 2.20497 2.20497"/>
          <joint name="hip" axis="0 1 0" limited="false"/>
          <geom name="pelvis" size="0.105 0.05" pos="0 0 0.07" quat="0 1 0 0" type="capsule" contype="0" conaffinity="0" mass="0" material="trousers"/>
          <geom name="trunk" size="0.11 0.152325" pos="0 0 0.312325" quat="0 1 0 0" type="capsule" contype="0" conaffinity="0" mass="0" material="shirt"/>
          <geom name="neck" size="0.042 0.111131" pos="0.005 0 0.595669" quat="0.0225016 0 -0.999747 0" type="capsule" contype="0" conaffinity="0" mass="0" material="skin"/>
          <geom name="head" size="0.102175 0.0858274 0.114437" pos="0.01 0 0.706687" type="ellipsoid" contype="0" conaffinity="0" mass="0" material="skin"/>
          <geom name="nose" size="0.018" pos="0.112175 0 0.656687" contype="0" conaffinity="0" mass="0" material="skin"/>
          <geom name="eye" size="0.011" pos="0.0856099 -0.0510877 0.721687" contype="0" conaffinity="0" mass="0" material="eye"/>
          <geom name="upper_arm" size="0.042 0.141578" pos="0 -0.13 0.343072" type="capsule" contype="0" conaffinity="0" mass="0" material="shirt"/>
          <geom name="forearm" size="0.033 0.135145" pos="0 -0.13 0.0663484" type="capsule" contype="0" conaffinity="0" mass="0" material="skin"/>
          <geom name="hand" size="0.04" pos="0 -0.13 -0.0987967" contype="0" conaffinity="0" mass="0" material="skin"/>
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
