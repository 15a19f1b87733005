<?xml version="1.0"?>
<!--
  The mopping room: the one lab floor that the people were filmed on and the robot mops (thesis
  §4.3.2 and §4.3.5: the same floor, "a yellow rectangle outline on the ground in the same location
  as the human demonstration video"). Both renderers load this file, so they cannot drift apart:
  the robot scene (mimic.robots.ur10e_models.MopArena: this room + the robot's pedestal) and the
  human footage (mimic.sources.mop_human.scene_xml: this room + the demonstrator, the mop, the
  blue sheet and the head-strap camera).

  Frame: the BOX frame, origin on the floor at the middle of the near tape edge's inner line,
  x = u forward into the box, y = v to the left, z up. The robot scene places the room at
  x = BOX_NEAR_X_M (0.90 m) in its world frame (robot base at the origin), the human scene at 0.
  Box: 3 ft (0.9144 m) deep x 4 ft (1.2192 m) across, inner rectangle x 0..0.9144, y ±0.6096,
  drawn as 5 cm wide tape (visual only: the mop slides over it).

  Light: one directional ceiling light plus the viewer's headlight; no shadows, no reflections
  (CPU rendering at several hundred frames/s). The floor is a plain two-tone tile, the far wall
  painted off-white. The third-person camera sits on a bench beside the box's right side
  (looking across the box to the left and down), where the footage's bench camera stood.
-->
<mujoco model="mop_room">
  <visual>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.45 0.45 0.45"/>
  </visual>
  <asset>
    <texture name="floor_tex" type="2d" builtin="checker" rgb1="0.72 0.70 0.66" rgb2="0.662 0.644 0.607" width="64" height="64"/>
    <material name="floor_mat" texture="floor_tex" texrepeat="10 10" reflectance="0"/>
    <material name="tape_yellow" rgba="0.95 0.85 0.05 1"/>
    <material name="wall_paint" rgba="0.80 0.78 0.72 1"/>
  </asset>
  <worldbody>
    <!-- contact: a hard floor; the pad's own contact parameters are in robots/mop/mop.xml -->
    <geom name="floor" type="plane" size="6 6 0.1" material="floor_mat" contype="1" conaffinity="1" condim="3"
          friction="0.6 0.005 0.0001" solref="0.02 1" solimp="0.9 0.95 0.005" group="1"/>
    <geom name="tape_near" type="box" pos="-0.025 0 0.001" size="0.025 0.6596 0.001" material="tape_yellow" contype="0" conaffinity="0" group="1"/>
    <geom name="tape_far" type="box" pos="0.9394 0 0.001" size="0.025 0.6596 0.001" material="tape_yellow" contype="0" conaffinity="0" group="1"/>
    <geom name="tape_left" type="box" pos="0.4572 0.6346 0.001" size="0.4572 0.025 0.001" material="tape_yellow" contype="0" conaffinity="0" group="1"/>
    <geom name="tape_right" type="box" pos="0.4572 -0.6346 0.001" size="0.4572 0.025 0.001" material="tape_yellow" contype="0" conaffinity="0" group="1"/>
    <geom name="wall" type="box" pos="3.2 0 1.2" size="0.05 6 1.2" material="wall_paint" contype="0" conaffinity="0" group="1"/>
    <light name="ceiling" pos="0.5 -1 3" dir="0 0.3 -1" directional="true" castshadow="false" diffuse="0.6 0.6 0.6"/>
    <camera name="third_person" mode="fixed" pos="0.3 -1.45 1.45" xyaxes="1 0 0 0 0.66 0.751" fovy="62"/>
  </worldbody>
</mujoco>
