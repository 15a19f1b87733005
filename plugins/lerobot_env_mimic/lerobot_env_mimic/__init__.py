"""mimic's environments as LeRobot env types, found by LeRobot's distribution-name convention.

Importing this package registers the gymnasium ids (:mod:`mimic.envs`) and the LeRobot env types
``mimic_pick_place`` and ``mimic_mop`` (:mod:`mimic.envs.lerobot_env`). The stock ``lerobot-*``
commands import it because the distribution's name starts with ``lerobot_env_``.
"""

from mimic.plugins import register_lerobot_envs

register_lerobot_envs()
