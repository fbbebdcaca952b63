<!--
  Barrett-like three-finger hand (BH8-280 / BH-262 kinematics), built from primitives.

  Frames (see README.md): the `palm` body frame is the palm frame. Origin at the palm centre on
  the palm surface, +z out of the palm (approach and closing direction), +y toward F3. At spread 0
  F1 (x = +25 mm) and F2 (x = -25 mm) stand side by side on the -y side, opposite F3.

  Every finger link has its own frame with z along the link, x along its closing hinge, and
  -y toward the inside of the hand; a positive joint angle closes the finger.

  Floating base: `hand_mocap` (a mocap body) is welded to the free body `palm` (`hand_weld`), so
  the solver treats the hand as a dynamic body driven by a stiff spring.

  TorqueSwitch: each finger has a proximal and a distal position actuator, both force limited.
  A controller sets the distal target to 1/3 of the proximal angle; when the proximal link is
  stopped it switches on the finger's lock equality (`fN_lock`, declared inactive) and drives
  the distal link on alone. See grasp_rl/executor.py.
-->
<mujoco model="barrett_hand">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"
          noslip_iterations="2"/>

  <default>
    <default class="barrett">
      <joint type="hinge" damping="0.02" armature="0.002" solreflimit="0.004 1"/>
      <default class="visual">
        <geom type="box" contype="0" conaffinity="0" group="2" density="0" mass="0"/>
      </default>
      <!-- Hand geoms collide with the world (bit 0) but never with each other. -->
      <default class="collision">
        <geom type="box" group="3" contype="2" conaffinity="1" condim="4"
              friction="1.0 0.005 0.0001" solref="0.004 1" solimp="0.9 0.95 0.001"/>
      </default>
      <default class="spread">
        <joint range="0 3.14159265" damping="0.05"/>
        <position kp="20" kv="0.4" ctrlrange="0 3.14159265" forcerange="-3 3"/>
      </default>
      <default class="proximal">
        <joint range="0 2.44"/>
        <position kp="10" kv="0.3" ctrlrange="0 2.44" forcerange="-1.5 1.5"/>
      </default>
      <default class="distal">
        <joint range="0 0.84"/>
        <position kp="5" kv="0.15" ctrlrange="0 0.84" forcerange="-0.5 0.5"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="shell" rgba="0.80 0.80 0.82 1"/>
    <material name="dark" rgba="0.12 0.12 0.13 1"/>
    <material name="link" rgba="0.22 0.22 0.24 1"/>
    <material name="pad" rgba="0.05 0.05 0.05 1"/>
    <material name="metal" rgba="0.55 0.56 0.60 1"/>
  </asset>

  <worldbody>
    <body name="hand_mocap" mocap="true"/>

    <body name="palm" childclass="barrett">
      <freejoint name="palm_free"/>
      <site name="palm_site" size="0.005" rgba="1 0 0 1" group="4"/>

      <!-- Palm plate, motor housing and F3's fixed knuckle: 0.6 kg together. -->
      <geom name="palm_plate" class="collision" size="0.048 0.058 0.010" pos="0 0 -0.010"
            mass="0.15"/>
      <geom name="palm_base" class="collision" type="cylinder" size="0.045 0.045"
            pos="0 0 -0.065" mass="0.42"/>
      <geom name="f3_knuckle" class="collision" size="0.0125 0.014 0.016" pos="0 0.050 0.016"
            mass="0.03"/>
      <geom class="visual" size="0.048 0.058 0.010" pos="0 0 -0.010" material="shell"/>
      <geom class="visual" type="cylinder" size="0.045 0.045" pos="0 0 -0.065" material="shell"/>
      <geom class="visual" type="cylinder" size="0.047 0.004" pos="0 0 -0.112" material="dark"/>
      <geom class="visual" size="0.040 0.050 0.001" pos="0 0 0.0005" material="dark"/>
      <geom class="visual" size="0.0125 0.014 0.016" pos="0 0.050 0.016" material="metal"/>

      <!-- F1: spread axis at (+25 mm, 0); the knuckle carries the proximal joint 50 mm out. -->
      <body name="f1_knuckle" pos="0.025 0 0">
        <joint name="f1_spread" class="spread" axis="0 0 1"/>
        <geom name="f1_knuckle" class="collision" size="0.0125 0.032 0.012"
              pos="0 -0.025 0.015" mass="0.03"/>
        <geom class="visual" size="0.0125 0.032 0.012" pos="0 -0.025 0.015" material="metal"/>
        <geom class="visual" type="cylinder" size="0.014 0.003" pos="0 0 0.003" material="dark"/>
        <body name="f1_proximal" pos="0 -0.050 0.034" quat="0 0 0 1">
          <joint name="f1_proximal" class="proximal" axis="1 0 0"/>
          <geom name="f1_proximal" class="collision" size="0.0125 0.010 0.040" pos="0 0 0.032"
                mass="0.09"/>
          <geom class="visual" size="0.0125 0.010 0.040" pos="0 0 0.032" material="link"/>
          <geom class="visual" type="cylinder" size="0.011 0.013" quat="0.7071068 0 0.7071068 0"
                material="dark"/>
          <!-- The distal link is bent 40 degrees inward at joint angle 0 (GraspIt! model). -->
          <body name="f1_distal" pos="0 0 0.070" quat="0.9396926207859084 0.3420201433256687 0 0">
            <joint name="f1_distal" class="distal" axis="1 0 0"/>
            <geom name="f1_distal" class="collision" size="0.011 0.009 0.0275" pos="0 0 0.0275"
                  mass="0.06"/>
            <geom class="visual" size="0.011 0.009 0.0275" pos="0 0 0.0275" material="link"/>
            <geom class="visual" size="0.0105 0.0015 0.022" pos="0 -0.009 0.030" material="pad"/>
            <site name="f1_tip" pos="0 0 0.055" size="0.004" rgba="0 1 0 1" group="4"/>
          </body>
        </body>
      </body>

      <!-- F2: mirror image of F1 about the palm's yz plane; its spread turns the other way. -->
      <body name="f2_knuckle" pos="-0.025 0 0">
        <joint name="f2_spread" class="spread" axis="0 0 -1"/>
        <geom name="f2_knuckle" class="collision" size="0.0125 0.032 0.012"
              pos="0 -0.025 0.015" mass="0.03"/>
        <geom class="visual" size="0.0125 0.032 0.012" pos="0 -0.025 0.015" material="metal"/>
        <geom class="visual" type="cylinder" size="0.014 0.003" pos="0 0 0.003" material="dark"/>
        <body name="f2_proximal" pos="0 -0.050 0.034" quat="0 0 0 1">
          <joint name="f2_proximal" class="proximal" axis="1 0 0"/>
          <geom name="f2_proximal" class="collision" size="0.0125 0.010 0.040" pos="0 0 0.032"
                mass="0.09"/>
          <geom class="visual" size="0.0125 0.010 0.040" pos="0 0 0.032" material="link"/>
          <geom class="visual" type="cylinder" size="0.011 0.013" quat="0.7071068 0 0.7071068 0"
                material="dark"/>
          <body name="f2_distal" pos="0 0 0.070" quat="0.9396926207859084 0.3420201433256687 0 0">
            <joint name="f2_distal" class="distal" axis="1 0 0"/>
            <geom name="f2_distal" class="collision" size="0.011 0.009 0.0275" pos="0 0 0.0275"
                  mass="0.06"/>
            <geom class="visual" size="0.011 0.009 0.0275" pos="0 0 0.0275" material="link"/>
            <geom class="visual" size="0.0105 0.0015 0.022" pos="0 -0.009 0.030" material="pad"/>
            <site name="f2_tip" pos="0 0 0.055" size="0.004" rgba="0 1 0 1" group="4"/>
          </body>
        </body>
      </body>

      <!-- F3: fixed to the palm at (0, +50 mm), closing toward -y. -->
      <body name="f3_proximal" pos="0 0.050 0.034">
        <joint name="f3_proximal" class="proximal" axis="1 0 0"/>
        <geom name="f3_proximal" class="collision" size="0.0125 0.010 0.040" pos="0 0 0.032"
              mass="0.09"/>
        <geom class="visual" size="0.0125 0.010 0.040" pos="0 0 0.032" material="link"/>
        <geom class="visual" type="cylinder" size="0.011 0.013" quat="0.7071068 0 0.7071068 0"
              material="dark"/>
        <body name="f3_distal" pos="0 0 0.070" quat="0.9396926207859084 0.3420201433256687 0 0">
          <joint name="f3_distal" class="distal" axis="1 0 0"/>
          <geom name="f3_distal" class="collision" size="0.011 0.009 0.0275" pos="0 0 0.0275"
                mass="0.06"/>
          <geom class="visual" size="0.011 0.009 0.0275" pos="0 0 0.0275" material="link"/>
          <geom class="visual" size="0.0105 0.0015 0.022" pos="0 -0.009 0.030" material="pad"/>
          <site name="f3_tip" pos="0 0 0.055" size="0.004" rgba="0 1 0 1" group="4"/>
        </body>
      </body>
    </body>
  </worldbody>

  <equality>
    <!-- MuJoCo's default stiffness: the palm stays within 0.4 mm of the mocap body while a
         grasp closes, and a stiffer weld costs ~25 % more solver time during the lift. -->
    <weld name="hand_weld" body1="hand_mocap" body2="palm" relpose="0 0 0 1 0 0 0"
          solref="0.02 1"/>
    <!-- One spread DOF: F2 mirrors F1. -->
    <joint name="spread_coupling" joint1="f2_spread" joint2="f1_spread" polycoef="0 1 0 0 0"
           solref="0.004 1"/>
    <!-- Worm-gear holds after a breakaway; eq_data[0] is set to the angle to hold. -->
    <joint name="f1_lock" joint1="f1_proximal" polycoef="0 0 0 0 0" active="false"
           solref="0.004 1"/>
    <joint name="f2_lock" joint1="f2_proximal" polycoef="0 0 0 0 0" active="false"
           solref="0.004 1"/>
    <joint name="f3_lock" joint1="f3_proximal" polycoef="0 0 0 0 0" active="false"
           solref="0.004 1"/>
  </equality>

  <actuator>
    <!-- ctrl layout: spread, then the three proximal servos, then the three distal servos. -->
    <position name="spread_motor" class="spread" joint="f1_spread"/>
    <position name="f1_proximal_motor" class="proximal" joint="f1_proximal"/>
    <position name="f2_proximal_motor" class="proximal" joint="f2_proximal"/>
    <position name="f3_proximal_motor" class="proximal" joint="f3_proximal"/>
    <position name="f1_distal_motor" class="distal" joint="f1_distal"/>
    <position name="f2_distal_motor" class="distal" joint="f2_distal"/>
    <position name="f3_distal_motor" class="distal" joint="f3_distal"/>
  </actuator>
</mujoco>
