<!--
  Tabletop scene: a table whose top surface is world z = 0, lights, cameras and the Barrett-like
  hand. grasp_rl.scene adds the object (a free body named `object`) programmatically.
-->
<mujoco model="tabletop">
  <include file="../assets/barrett_hand/barrett_hand.xml"/>

  <compiler angle="radian" autolimits="true"/>

  <statistic center="0 0 0.1" extent="0.6"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="150" elevation="-25"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512"
             height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5"
              reflectance="0.2"/>
    <material name="tabletop" rgba="0.62 0.48 0.34 1"/>
  </asset>

  <worldbody>
    <light pos="0 0 1.5" dir="0 0 -1" directional="true"/>
    <light pos="0.6 -0.6 1.2" dir="-0.5 0.5 -1" diffuse="0.4 0.4 0.4"/>
    <geom name="floor" type="plane" size="0 0 0.05" pos="0 0 -0.75" material="groundplane"
          contype="1" conaffinity="3"/>
    <body name="table">
      <!-- Top surface at z = 0. Priority 2 wins over the object's 1: object-table contacts
           use the table's friction and condim 3 (no torsional rows: a multi-part object
           rests on many contacts, and they cost solver time). -->
      <geom name="table" type="box" size="0.4 0.4 0.02" pos="0 0 -0.02" material="tabletop"
            contype="1" conaffinity="3" condim="3" priority="2" friction="0.8 0.005 0.0001"
            solref="0.004 1"/>
      <geom type="box" size="0.02 0.02 0.355" pos="0.36 0.36 -0.395" rgba="0.3 0.25 0.2 1"
            contype="0" conaffinity="0"/>
      <geom type="box" size="0.02 0.02 0.355" pos="-0.36 0.36 -0.395" rgba="0.3 0.25 0.2 1"
            contype="0" conaffinity="0"/>
      <geom type="box" size="0.02 0.02 0.355" pos="0.36 -0.36 -0.395" rgba="0.3 0.25 0.2 1"
            contype="0" conaffinity="0"/>
      <geom type="box" size="0.02 0.02 0.355" pos="-0.36 -0.36 -0.395" rgba="0.3 0.25 0.2 1"
            contype="0" conaffinity="0"/>
    </body>
    <camera name="front" pos="0.55 -0.55 0.40" xyaxes="0.707 0.707 0 -0.3 0.3 0.9"/>
    <camera name="top" pos="0 0 0.8" xyaxes="1 0 0 0 1 0"/>
  </worldbody>
</mujoco>
