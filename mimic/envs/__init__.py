"""Gymnasium environments over mimic's robot adapters, registered with gymnasium and LeRobot.

=========================  ==========================  ===========================================
gymnasium id               LeRobot ``--env.type``      task
=========================  ==========================  ===========================================
``mimic/BaxterPickPlace-v0``  ``mimic_pick_place``     Baxter moves a box from A to B (thesis ch. 2)
``mimic/UR10eMop-v0``         ``mimic_mop``            UR10e mops along a demonstrated path (ch. 4)
``mimic/BaxterPickPlaceTeleop-v0``  ``mimic_pick_place``  the same task through a correspondence model,
                              ``--env.operator=true``  the simulated VR operator in the loop (ch. 2)
=========================  ==========================  ===========================================

Importing this package registers the gymnasium ids (the environments themselves load lazily, by
entry-point string). The LeRobot env types live in :mod:`mimic.envs.lerobot_env`, which stock
LeRobot CLIs find through the ``lerobot_env_mimic`` distribution (or
``--env.discover_packages_path=mimic.envs``). The teleoperation variant lives with the operator in
:mod:`mimic.teleop.pick_place_env`; it is registered here by entry-point string (nothing imported).
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

PICK_PLACE_ID = "mimic/BaxterPickPlace-v0"
MOP_ID = "mimic/UR10eMop-v0"
PICK_PLACE_TELEOP_ID = "mimic/BaxterPickPlaceTeleop-v0"
PICK_PLACE_MAX_STEPS = 600  # 30 s at 20 Hz (the oracle operator needs 6-8 s)
MOP_MAX_STEPS = 1800  # 60 s at 30 Hz; an episode ends with its reference path (10-40 s)

if PICK_PLACE_ID not in registry:
    register(
        PICK_PLACE_ID,
        entry_point="mimic.envs.pick_place:PickPlaceEnv",
        max_episode_steps=PICK_PLACE_MAX_STEPS,
    )
if PICK_PLACE_TELEOP_ID not in registry:
    register(
        PICK_PLACE_TELEOP_ID,
        entry_point="mimic.teleop.pick_place_env:TeleopPickPlaceEnv",
        max_episode_steps=PICK_PLACE_MAX_STEPS,
    )
if MOP_ID not in registry:
    register(MOP_ID, entry_point="mimic.envs.mop:MopEnv", max_episode_steps=MOP_MAX_STEPS)
