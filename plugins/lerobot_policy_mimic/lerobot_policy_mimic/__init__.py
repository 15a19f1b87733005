"""mimic's LeRobot policy types and reward model, found by LeRobot's distribution-name convention.

Importing this package registers the policy types ``mimic_correspondence`` and ``mimic_pilqr``
(:mod:`mimic.policies.lerobot_plugin`) and the reward model ``mimic_tcn``. The stock ``lerobot-*``
commands import it because the distribution's name starts with ``lerobot_policy_``.
"""

from mimic.plugins import register_lerobot_policies

register_lerobot_policies()
