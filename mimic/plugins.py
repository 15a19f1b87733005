"""Every plug-in of the ``mimic`` command, by name, in one place.

Each target is a module that provides ``add_arguments(parser, argv)`` and ``run(args) -> int``
(record kinds may instead provide a source factory; see :mod:`mimic.commands.record`). Bench suites
provide ``run(quick: bool) -> list[mimic.bench.BenchRow]``; demo steps provide
``run(ctx: mimic.demo.DemoContext) -> mimic.demo.DemoSection``.
"""

from __future__ import annotations

import importlib

from mimic.registry import Entry, Registry

RECORD_KINDS = Registry(
    "dataset kind",
    {
        "baxter-motion": Entry(
            "mimic.sources.baxter_motion", "smooth random joint-space motions of both Baxter arms"
        ),
        "vive-baxter": Entry(
            "mimic.sources.vive", "simulated Vive operator + Baxter trainer pairs (thesis ch. 2)"
        ),
        "pointing": Entry(
            "mimic.sources.pointing", "simulated Kinect goal-pointing teleoperation (thesis ch. 3)"
        ),
        "mop-video": Entry("mimic.sources.mop_video", "raw two-camera human mopping footage (thesis ch. 4)"),
        "pick-place": Entry(
            "mimic.teleop.pick_place_record",
            "the oracle VR operator doing Baxter pick-and-place in mimic/BaxterPickPlace-v0 (ch. 2)",
        ),
    },
)

IMPORTERS = Registry(
    "importer",
    {
        "cad120": Entry(
            "mimic.data.importers.cad120", "Cornell CAD-120 skeleton/label files → goal trajectories"
        ),
        "mop-videos": Entry(
            "mimic.data.importers.mop_videos", "raw multi-view mop footage → synced video dataset"
        ),
        "ros2-bag": Entry(
            "mimic.data.importers.ros2_bag", "ROS 2 bag (MCAP) topics → a dataset of a mimic kind"
        ),
    },
)

TRAINERS = Registry(
    "policy",
    {
        "correspondence": Entry(
            "mimic.policies.correspondence.train", "Vive → Baxter joint correspondence models"
        ),
        "goal-ioc": Entry("mimic.policies.goal_ioc.train", "inverse LQR / MDP goal prediction"),
        "tcn": Entry("mimic.policies.tcn.train", "multi-view Time-Contrastive Network embedding"),
        "pilqr": Entry("mimic.policies.pilqr.train", "PILQR on the UR10e mop with the TCN reward"),
        "mop-tracking": Entry("mimic.policies.mop_tracking.train", "tracking + IK mopping baseline"),
    },
)

EVALUATORS = Registry(
    "evaluation",
    {
        "correspondence": Entry("mimic.eval.correspondence", "Tables I-III and Figure 7 (thesis ch. 2)"),
        "goal-ioc": Entry("mimic.eval.goal", "Tables V-VI and Figure 10 (thesis ch. 3)"),
        "mop": Entry("mimic.eval.mop", "Table VII (thesis ch. 4)"),
    },
)

TELEOP_TASKS = Registry(
    "teleop task",
    {
        "pick-place": Entry(
            "mimic.teleop.pick_place", "Baxter pick-and-place through a correspondence model (Table IV)"
        ),
        "pointing": Entry("mimic.teleop.pointing", "goal-predictive assisted pointing teleoperation"),
    },
)

ROBOTS = Registry(
    "robot",
    {
        "baxter": Entry(
            "mimic.robots.baxter:BaxterAdapter", "Rethink Baxter (robosuite's MJCF), two 7-DoF arms"
        ),
        "ur10e-mop": Entry("mimic.robots.ur10e_mop:UR10eMopAdapter", "UR10e on a pedestal holding a mop"),
    },
)

BENCH_SUITES = Registry(
    "bench suite",
    {
        "foundation": Entry("mimic.bench.foundation", "replay, rendering, recorder and run-log speed"),
        "correspondence": Entry("mimic.bench.correspondence", "MLP vs SVR inference, training time"),
        "goal": Entry("mimic.bench.goal", "online goal posterior update, training time"),
        "mop": Entry("mimic.bench.mop", "TCN embedding, PILQR iteration split, torchrl workers"),
        "long": Entry("mimic.bench.long", "hour-long recordings: memory and add_frame drift (--long)"),
    },
)

DEMO_STEPS = Registry(
    "demo step",
    {
        "1-foundation": Entry("mimic.demo.foundation", "record baxter-motion, replay it, show the run logs"),
        "2-correspondence": Entry(
            "mimic.demo.correspondence", "Vive → Baxter: record, train, Tables I-III, teleop"
        ),
        "3-goal": Entry("mimic.demo.goal", "goal prediction: record, train, Table V, Figure 10"),
        "4-mop": Entry("mimic.demo.mop", "mopping: footage, import, tracking+IK, TCN+PILQR, Table VII"),
    },
)

# -- mimic inside LeRobot ------------------------------------------------------------------------
# The modules whose import registers mimic's LeRobot types (``@PreTrainedConfig.register_subclass``,
# ``@EnvConfig.register_subclass``, ``@RewardModelConfig.register_subclass``). The plug-in
# distributions ``lerobot_policy_mimic`` and ``lerobot_env_mimic`` (plugins/ in the repository),
# which LeRobot imports by name, call the two functions below; without them the stock commands
# take ``--policy.discover_packages_path=mimic.policies.lerobot_plugin`` /
# ``--env.discover_packages_path=mimic.envs``, which import the same modules.

LEROBOT_POLICY_MODULES = (
    "mimic.policies.lerobot_plugin.configuration_mimic_correspondence",
    "mimic.policies.lerobot_plugin.modeling_mimic_correspondence",
    "mimic.policies.lerobot_plugin.processor_mimic_correspondence",
    "mimic.policies.lerobot_plugin.configuration_mimic_pilqr",
    "mimic.policies.lerobot_plugin.modeling_mimic_pilqr",
    "mimic.policies.lerobot_plugin.processor_mimic_pilqr",
    "mimic.policies.lerobot_plugin.configuration_mimic_tcn",
    "mimic.policies.lerobot_plugin.modeling_mimic_tcn",
    "mimic.policies.lerobot_plugin.processor_mimic_tcn",
)
LEROBOT_ENV_MODULES = ("mimic.envs", "mimic.envs.lerobot_env")


def register_lerobot_policies() -> None:
    """Register mimic's LeRobot policy types and reward model (imports their modules)."""
    for name in LEROBOT_POLICY_MODULES:
        importlib.import_module(name)


def register_lerobot_envs() -> None:
    """Register mimic's gymnasium ids and LeRobot env types (imports their modules)."""
    for name in LEROBOT_ENV_MODULES:
        importlib.import_module(name)
