<?xml version="1.0"?>
<!--
  The robot's mopping scene (a robosuite arena): the robot's pedestal. The room itself (floor, the
  yellow 3 ft x 4 ft outline, the wall, the light and the static third-person camera) is
  robots/scene/mop_room.xml, shared with the human footage; MopArena adds it here, placed at
  x = 0.90 m (the box's near edge, mimic.robots.ur10e_scene.BOX_NEAR_X_M).

  World frame: origin on the floor below the robot base, x forward (towards the box), z up.
  Pedestal: 0.80 m tall steel stand (a real UR stand's height range is 0.6-0.9 m); the robot base
  is placed on its top.
-->
<mujoco model="mop_arena">
  <asset>
    <material name="stand_grey" rgba="0.35 0.36 0.38 1"/>
  </asset>
  <worldbody>
    <!-- pedestal (visual only: the robot base is welded to it) -->
    <geom name="pedestal_column" type="box" pos="0 0 0.40" size="0.09 0.09 0.39" material="stand_grey" contype="0" conaffinity="0" group="1"/>
    <geom name="pedestal_plate" type="box" pos="0 0 0.79" size="0.13 0.13 0.01" material="stand_grey" contype="0" conaffinity="0" group="1"/>
    <geom name="pedestal_foot" type="box" pos="0 0 0.01" size="0.30 0.30 0.01" material="stand_grey" contype="0" conaffinity="0" group="1"/>
  </worldbody>
</mujoco>
