"""The ``pick-place`` kind (Baxter pick-and-place in ``mimic/BaxterPickPlace-v0``, thesis §2.4.6.2).

Its features are the environment's observation under the dataset keys (``mimic.envs.base``) and
the action: 7 right-arm joint targets and the gripper command. Shared by the environment, the
recorder (``mimic record pick-place``) and the rollout datasets of ``lerobot-eval``.
"""

from __future__ import annotations

KIND = "pick-place"
TASK = "pick up the white box and place it on the target"
RIGHT_JOINTS = ("right_s0", "right_s1", "right_e0", "right_e1", "right_w0", "right_w1", "right_w2")
ACTION_NAMES = [*RIGHT_JOINTS, "right_gripper"]
GOAL_STATE_NAMES = ["right_gripper.pos", "target.x", "target.y"]  # after the 14 joint positions
BOX_STATE_NAMES = ("box.x", "box.y", "box.z")  # observation.environment_state with box_state (world, m)
