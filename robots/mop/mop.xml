<?xml version="1.0"?>
<!--
  A Swiffer-style floor mop as a robosuite gripper (robosuite's gripper-XML format; robosuite adds
  the "gripper0_" prefix). The handle is fixed to the tool flange along the tool axis (z); at its
  end a 2-DoF passive universal joint (pitch about y, roll about x, lightly damped, no spring)
  carries the flat head: it hangs level under gravity (its centre of mass is below the joint) and
  lies flat on the floor whatever the handle's tilt.

  Sizes: handle 1.10 m (aluminium tube, 0.25 kg, radius 12 mm, including the 3D-printed flange
  adapter); head 0.26 x 0.11 x 0.02 m, 0.15 kg (Swiffer Sweeper head 10.4 x 4.3 in).
  Contact: the head pad is soft (solref 0.02 s time constant, damping ratio 1; solimp 0.9-0.95
  over 5 mm) with a high sliding friction (0.6), as a wet pad on a hard floor.

  Camera: "head_cam" (robosuite: "gripper0_head_cam"), the robot's first-person view, on a bracket
  above the flange looking down the handle at the head (the thesis: "a first-person camera attached
  on top of the robotic arm"); it moves with the tool like the demonstrator's head camera.

  Frames: body "eef" (site "mop_joint") = the universal-joint centre (the IK target frame of the
  tracking baseline: its orientation is the handle's); body "pad_bottom" (site "mop_head") = the
  centre of the pad's bottom face.
-->
<mujoco model="mop">
  <asset>
    <material name="mop_handle" rgba="0.75 0.75 0.78 1"/>
    <material name="mop_head" rgba="0.15 0.65 0.25 1"/>
    <material name="mop_pad" rgba="0.95 0.95 0.92 1"/>
    <material name="mop_head_cam" rgba="0.1 0.1 0.1 1"/>
  </asset>
  <worldbody>
    <body name="mop_root" pos="0 0 0">
      <inertial pos="0 0 0.55" mass="0.25" diaginertia="0.0252 0.0252 0.00002"/>
      <geom name="adapter" type="cylinder" pos="0 0 0.02" size="0.04 0.02" material="mop_pad" contype="0" conaffinity="0" group="1"/>
      <geom name="handle" type="capsule" fromto="0 0 0.02 0 0 1.10" size="0.012" material="mop_handle" contype="1" conaffinity="0" group="1"/>
      <!-- the robot's first-person camera, on a bracket 0.25 m above the flange, looking down the handle
           at the head as the demonstrator's head camera looks at the mop (fovy 75 as that camera) -->
      <geom name="camera_bracket" type="box" pos="0 0.14 -0.10" size="0.01 0.11 0.01" material="mop_handle" contype="0" conaffinity="0" group="1"/>
      <geom name="camera_body" type="box" pos="0 0.25 -0.10" size="0.03 0.025 0.025" material="mop_head_cam" contype="0" conaffinity="0" group="1"/>
      <camera name="head_cam" pos="0 0.25 -0.10" xyaxes="-1 0 0 0 0.9785 0.2039" fovy="75"/>
      <body name="eef" pos="0 0 1.10">
        <site name="grip_site" pos="0 0 0" size="0.01 0.01 0.01" rgba="1 0 0 0.5" type="sphere" group="2"/>
        <site name="ee_x" pos="0.1 0 0" size="0.005 .1" quat="0.707105 0 0.707108 0" rgba="1 0 0 0" type="cylinder" group="2"/>
        <site name="ee_y" pos="0 0.1 0" size="0.005 .1" quat="0.707105 0.707108 0 0" rgba="0 1 0 0" type="cylinder" group="2"/>
        <site name="ee_z" pos="0 0 0.1" size="0.005 .1" quat="1 0 0 0" rgba="0 0 1 0" type="cylinder" group="2"/>
        <site name="grip_site_cylinder" pos="0 0 0" size="0.005 0.01" rgba="0 1 0 0.3" type="cylinder" group="2"/>
        <site name="mop_joint" pos="0 0 0" size="0.012" rgba="1 0.5 0 1" group="2"/>
        <body name="head_gimbal" pos="0 0 0">
          <inertial pos="0 0 0" mass="0.02" diaginertia="1e-5 1e-5 1e-5"/>
          <joint name="head_pitch" type="hinge" axis="0 1 0" range="-1.2 1.2" damping="0.05" armature="0.002"/>
          <body name="head" pos="0 0 0">
            <joint name="head_roll" type="hinge" axis="1 0 0" range="-1.2 1.2" damping="0.05" armature="0.002"/>
            <inertial pos="0 0 0.02" mass="0.15" diaginertia="0.000155 0.00085 0.001"/>
            <geom name="head_block" type="box" pos="0 0 0.012" size="0.04 0.03 0.012" material="mop_head" contype="0" conaffinity="0" group="1"/>
            <geom name="head_pad" type="box" pos="0 0 0.032" size="0.13 0.055 0.008" material="mop_head" contype="1" conaffinity="0" group="1"
                  friction="0.6 0.005 0.0001" solref="0.02 1" solimp="0.9 0.95 0.005"/>
            <geom name="head_cloth" type="box" pos="0 0 0.0375" size="0.13 0.055 0.0015" material="mop_pad" contype="0" conaffinity="0" group="1"/>
            <!-- a body (not only a site) so that pinocchio gets the frame right: its MJCF parser
                 places sites of fixed child bodies relative to the wrong parent -->
            <body name="pad_bottom" pos="0 0 0.040">
              <site name="mop_head" pos="0 0 0" size="0.01" rgba="0 0 1 1" group="2"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
