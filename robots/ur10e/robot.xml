<?xml version="1.0"?>
<!--
  Universal Robots UR10e, low-poly (primitive geoms only, for fast CPU rendering), in robosuite's
  robot-XML format (bodies/joints/actuators without prefixes; robosuite adds "robot0_").

  Kinematics: body frames are the standard DH frames of the UR10e (Universal Robots, "DH parameters
  for calculations of kinematics and dynamics"):
      d1 0.1807, a2 -0.6127, a3 -0.57155, d4 0.17415, d5 0.11985, d6 0.11655 m,
      alpha = (pi/2, 0, 0, pi/2, -pi/2, 0).
  Body "shoulder_link" holds joint 1 (axis z at the base origin); body i+1 sits at
  Tz(d_i) Tx(a_i) Rx(alpha_i) from body i, so FK equals the DH product exactly (a test checks it).
  "right_hand" is the tool flange (DH frame 6, z = tool axis).

  Dynamics: link masses and centres of mass are UR's published values for the UR10e
  (7.369, 13.051, 3.989, 2.1, 1.98, 0.615 kg = 29.1 kg of moving links; with the ~4.4 kg base
  housing on the pedestal this is the datasheet's 33.5 kg). UR publishes no e-series inertia
  tensors there: the diagonal inertias are those of uniform cylinders of each link's length.
  Joint range +-2 pi (datasheet); velocity limits 120/120/180/180/180/180 deg/s and torque limits
  330/330/150/56/56/56 N m are enforced by the adapter and the motor ctrlrange.
-->
<mujoco model="ur10e">
  <compiler angle="radian"/>
  <actuator>
    <!-- torque motors as in robosuite's own UR5e; the mimic adapter closes a PD loop on them -->
    <motor name="torq_j1" joint="shoulder_pan_joint" ctrllimited="true" ctrlrange="-330 330"/>
    <motor name="torq_j2" joint="shoulder_lift_joint" ctrllimited="true" ctrlrange="-330 330"/>
    <motor name="torq_j3" joint="elbow_joint" ctrllimited="true" ctrlrange="-150 150"/>
    <motor name="torq_j4" joint="wrist_1_joint" ctrllimited="true" ctrlrange="-56 56"/>
    <motor name="torq_j5" joint="wrist_2_joint" ctrllimited="true" ctrlrange="-56 56"/>
    <motor name="torq_j6" joint="wrist_3_joint" ctrllimited="true" ctrlrange="-56 56"/>
  </actuator>
  <asset>
    <material name="ur_blue" rgba="0.49 0.68 0.80 1"/>
    <material name="ur_grey" rgba="0.82 0.82 0.82 1"/>
    <material name="ur_black" rgba="0.08 0.08 0.08 1"/>
  </asset>
  <default>
    <!-- robot geoms touch the floor but not each other (contype 1, conaffinity 0); each geom
         also says group="1" itself, because robosuite recolours geoms it does not see in group 1 -->
    <geom contype="1" conaffinity="0"/>
  </default>
  <worldbody>
    <body name="base" pos="0 0 0">
      <inertial pos="0 0 0.04" mass="4.4" diaginertia="0.0107 0.0107 0.0124"/>
      <geom name="base_housing" group="1" type="cylinder" pos="0 0 0.04" size="0.095 0.04" material="ur_black" contype="0"/>
      <!-- a fixed overview camera ("mast"), on a mast on the robot stand beside the arm, looking at the work
           area (the first-person camera the TCN reward uses is on the mop's handle bracket: robots/mop/mop.xml) -->
      <!-- (base frame: the scene yaws the base by pi, so base -x is the world's forward +x) -->
      <body name="camera_mast" pos="0.25 0.35 0">
        <geom name="camera_mast_pole" group="1" type="cylinder" pos="0 0 0.5" size="0.015 0.5" material="ur_black" contype="0"/>
        <geom name="camera_body" group="1" type="box" pos="0 0 1.02" size="0.04 0.03 0.03" material="ur_black" contype="0"/>
        <camera name="mast" mode="fixed" pos="-0.04 0 1.02" xyaxes="0 1 0 -0.77 0 0.64" fovy="65"/>
      </body>
      <body name="shoulder_link" pos="0 0 0" quat="1 0 0 0">
        <!-- DH row 1: d=0.1807 a=0 alpha=1.5708; UR mass 7.369 kg, COM [0.021, 0.0, 0.027] in DH frame 1 -->
        <inertial pos="0.021 -0.027 0.1807" mass="7.369" diaginertia="0.030414 0.030414 0.0207253"/>
        <joint name="shoulder_pan_joint" axis="0 0 1" range="-6.283185 6.283185" damping="5" armature="1.0" frictionloss="0.1"/>
        <geom name="shoulder_link_joint" group="1" type="cylinder" size="0.075 0.075" material="ur_blue"/>
        <geom name="shoulder_link_link" group="1" type="capsule" fromto="0 0 0 0 0 0.1807" size="0.060" material="ur_grey"/>
        <body name="upper_arm_link" pos="0 0 0.1807" quat="0.707107 0.707107 0 0">
          <!-- DH row 2: d=0 a=-0.6127 alpha=0; UR mass 13.051 kg, COM [0.38, 0.0, 0.158] in DH frame 2 -->
          <inertial pos="-0.2327 0 0.158" mass="13.051" diaginertia="0.0367059 0.426633 0.426633"/>
          <joint name="shoulder_lift_joint" axis="0 0 1" range="-6.283185 6.283185" damping="5" armature="1.0" frictionloss="0.1"/>
          <geom name="upper_arm_link_joint" group="1" type="cylinder" size="0.075 0.075" material="ur_blue"/>
          <geom name="upper_arm_link_link" group="1" type="capsule" fromto="0 0 0 -0.6127 0 0" size="0.060" material="ur_grey"/>
          <body name="forearm_link" pos="-0.6127 0 0" quat="1 0 0 0">
            <!-- DH row 3: d=0 a=-0.57155 alpha=0; UR mass 3.989 kg, COM [0.24, 0.0, 0.068] in DH frame 3 -->
            <inertial pos="-0.33155 0 0.068" mass="3.989" diaginertia="0.0071802 0.11218 0.11218"/>
            <joint name="elbow_joint" axis="0 0 1" range="-6.283185 6.283185" damping="3" armature="0.5" frictionloss="0.1"/>
            <geom name="forearm_link_joint" group="1" type="cylinder" size="0.060 0.060" material="ur_blue"/>
            <geom name="forearm_link_link" group="1" type="capsule" fromto="0 0 0 -0.57155 0 0" size="0.048" material="ur_grey"/>
            <body name="wrist_1_link" pos="-0.57155 0 0" quat="1 0 0 0">
              <!-- DH row 4: d=0.17415 a=0 alpha=1.5708; UR mass 2.1 kg, COM [0.0, 0.007, 0.018] in DH frame 4 -->
              <inertial pos="0 -0.018 0.18115" mass="2.1" diaginertia="0.00637056 0.00637056 0.00212625"/>
              <joint name="wrist_1_joint" axis="0 0 1" range="-6.283185 6.283185" damping="1" armature="0.2" frictionloss="0.1"/>
              <geom name="wrist_1_link_joint" group="1" type="cylinder" size="0.045 0.045" material="ur_blue"/>
              <geom name="wrist_1_link_link" group="1" type="capsule" fromto="0 0 0 0 0 0.17415" size="0.036" material="ur_grey"/>
              <body name="wrist_2_link" pos="0 0 0.17415" quat="0.707107 0.707107 0 0">
                <!-- DH row 5: d=0.11985 a=0 alpha=-1.5708; UR mass 1.98 kg, COM [0.0, 0.007, 0.018] in DH frame 5 -->
                <inertial pos="0 0.018 0.11285" mass="1.98" diaginertia="0.00337244 0.00337244 0.00200475"/>
                <joint name="wrist_2_joint" axis="0 0 1" range="-6.283185 6.283185" damping="1" armature="0.2" frictionloss="0.1"/>
                <geom name="wrist_2_link_joint" group="1" type="cylinder" size="0.045 0.045" material="ur_blue"/>
                <geom name="wrist_2_link_link" group="1" type="capsule" fromto="0 0 0 0 0 0.11985" size="0.036" material="ur_grey"/>
                <body name="wrist_3_link" pos="0 0 0.11985" quat="0.707107 -0.707107 0 0">
                  <!-- DH row 6: d=0.11655 a=0 alpha=0; UR mass 0.615 kg, COM [0, 0, -0.026] in DH frame 6 -->
                  <inertial pos="0 0 0.09055" mass="0.615" diaginertia="0.00100752 0.00100752 0.000622687"/>
                  <joint name="wrist_3_joint" axis="0 0 1" range="-6.283185 6.283185" damping="1" armature="0.2" frictionloss="0.1"/>
                  <geom name="wrist_3_link_joint" group="1" type="cylinder" size="0.045 0.045" material="ur_blue"/>
                  <geom name="wrist_3_link_link" group="1" type="capsule" fromto="0 0 0 0 0 0.11655" size="0.036" material="ur_grey"/>
                  <body name="right_hand" pos="0 0 0.11655" quat="1 0 0 0">
                    <!-- the tool flange (DH frame 6): the gripper (mop) attaches here; z = tool axis -->
                    <site name="flange" size="0.01" rgba="1 0 0 1" group="2"/>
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
