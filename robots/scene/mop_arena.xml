<?xml version="1.0"?>
<!--
  The robot's mopping scene (a robosuite arena): a floor, the yellow 3 ft x 4 ft outline where the
  mop works, the robot's pedestal, lights and the static third-person camera.

  World frame: origin on the floor below the robot base, x forward (towards the box), z up.
  Box: 4 ft (1.2192 m) across (y) x 3 ft (0.9144 m) deep (x), near edge at x = 0.90 m, centred at
  y = 0, drawn as 5 cm wide tape (visual only; the mop slides over it). Its inner corners, which
  mimic.robots.ur10e_scene.BOX_CORNERS_WORLD_M lists, are the reference for pixel -> world.
  Pedestal: 0.80 m tall steel stand (a real UR stand's height range is 0.6-0.9 m); the robot base
  is placed on its top.
  No shadows, no multisampling, no reflections: CPU rendering at several hundred frames/s.
-->
<mujoco model="mop_arena">
  <asset>
    <texture name="floor_tex" type="2d" builtin="checker" rgb1="0.55 0.52 0.48" rgb2="0.50 0.47 0.43" width="64" height="64"/>
    <material name="floor_mat" texture="floor_tex" texrepeat="8 8" reflectance="0"/>
    <material name="tape_yellow" rgba="0.95 0.85 0.05 1"/>
    <material name="stand_grey" rgba="0.35 0.36 0.38 1"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="4 4 0.1" material="floor_mat" contype="1" conaffinity="1" condim="3"
          friction="0.6 0.005 0.0001" solref="0.02 1" solimp="0.9 0.95 0.005" group="1"/>
    <!-- yellow tape outline: inner rectangle x 0.90..1.8144, y -0.6096..0.6096 -->
    <geom name="tape_near" type="box" pos="0.875 0 0.001" size="0.025 0.6596 0.001" material="tape_yellow" contype="0" conaffinity="0" group="1"/>
    <geom name="tape_far" type="box" pos="1.8394 0 0.001" size="0.025 0.6596 0.001" material="tape_yellow" contype="0" conaffinity="0" group="1"/>
    <geom name="tape_left" type="box" pos="1.3572 0.6346 0.001" size="0.4572 0.025 0.001" material="tape_yellow" contype="0" conaffinity="0" group="1"/>
    <geom name="tape_right" type="box" pos="1.3572 -0.6346 0.001" size="0.4572 0.025 0.001" material="tape_yellow" contype="0" conaffinity="0" group="1"/>
    <!-- pedestal (visual only: the robot base is welded to it) -->
    <geom name="pedestal_column" type="box" pos="0 0 0.40" size="0.09 0.09 0.39" material="stand_grey" contype="0" conaffinity="0" group="1"/>
    <geom name="pedestal_plate" type="box" pos="0 0 0.79" size="0.13 0.13 0.01" material="stand_grey" contype="0" conaffinity="0" group="1"/>
    <geom name="pedestal_foot" type="box" pos="0 0 0.01" size="0.30 0.30 0.01" material="stand_grey" contype="0" conaffinity="0" group="1"/>
    <light name="key" pos="1.0 -1.0 3.0" dir="0 0.3 -1" directional="true" castshadow="false" diffuse="0.7 0.7 0.7"/>
    <light name="fill" pos="-1.0 1.0 3.0" dir="0.3 -0.3 -1" directional="true" castshadow="false" diffuse="0.3 0.3 0.3"/>
    <!-- static third-person camera on a bench beside the work area, looking at the box -->
    <camera name="third_person" mode="targetbody" target="box_centre" pos="1.95 -1.75 1.45" fovy="50"/>
    <body name="box_centre" pos="1.3572 0 0"/>
  </worldbody>
</mujoco>
