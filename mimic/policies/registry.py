"""Every policy type by name, and :func:`load_policy`, which dispatches on a checkpoint's type.

The types are the ``"type"`` field of a checkpoint's ``config.json``. ``mimic_correspondence`` and
``mimic_pilqr`` are the LeRobot-layout checkpoints of the same policies (written by
``lerobot-train`` or by exporting a mimic checkpoint, see :mod:`mimic.policies.lerobot_plugin`);
their mimic classes read both layouts.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from mimic.errors import CheckpointError, UnknownNameError
from mimic.policies.checkpoint import CONFIG_FILE, read_json, stored_type
from mimic.registry import Entry, Registry

if TYPE_CHECKING:  # the contract imports torch; naming a type must not
    from mimic.policies.base import Policy

POLICY_TYPES = Registry(
    "policy type",
    {
        "correspondence": Entry(
            "mimic.policies.correspondence.policy:CorrespondencePolicy",
            "Vive → Baxter joints: linear, kernel ridge, SVR or the deep MLP (thesis ch. 2)",
        ),
        "mimic_correspondence": Entry(
            "mimic.policies.correspondence.policy:CorrespondencePolicy",
            "the same, as trained by lerobot-train (LeRobot layout)",
        ),
        "goal-ioc": Entry(
            "mimic.policies.goal_ioc.policy:GoalIOCPolicy", "inverse-LQR goal predictor (thesis ch. 3)"
        ),
        "tcn": Entry("mimic.policies.tcn.policy:TcnEmbedder", "Time-Contrastive Network embedding (ch. 4)"),
        "pilqr": Entry(
            "mimic.policies.pilqr.policy:PilqrPolicy", "PILQR time-varying linear-Gaussian mop controller"
        ),
        "mimic_pilqr": Entry(
            "mimic.policies.pilqr.policy:PilqrPolicy", "the same, exported in the LeRobot layout"
        ),
        "mop-tracking": Entry(
            "mimic.policies.mop_tracking.policy:TrackingPolicy", "tracking + IK mopping joint trajectory"
        ),
    },
)


def policy_type(ckpt_dir: str | Path) -> str:
    """The ``"type"`` stored in ``ckpt_dir/config.json`` (format-1 checkpoints: ``"kind"``)."""
    kind = stored_type(read_json(ckpt_dir))
    if kind is None:
        raise CheckpointError(
            f"{Path(ckpt_dir) / CONFIG_FILE}: no 'type' field; known policy types: "
            f"{', '.join(POLICY_TYPES.names())}"
        )
    return kind


def policy_class(name: str) -> type[Policy]:
    """The class of policy type ``name``; an unknown name lists the known ones."""
    cls: type[Policy] = POLICY_TYPES.load(name)
    return cls


def load_policy(ckpt_dir: str | Path, expected: tuple[str, ...] | None = None) -> Policy:
    """Load any mimic checkpoint folder by the type in its ``config.json``.

    ``expected``: the types the caller can use (e.g. ``("correspondence", "mimic_correspondence")``);
    another type raises a :class:`CheckpointError` naming both.
    """
    kind = policy_type(ckpt_dir)
    if kind not in POLICY_TYPES:
        raise UnknownNameError(f"policy type (in {Path(ckpt_dir) / CONFIG_FILE})", kind, POLICY_TYPES.names())
    if expected is not None and kind not in expected:
        raise CheckpointError(
            f"{ckpt_dir}: a {kind!r} checkpoint, expected {' or '.join(map(repr, expected))}"
        )
    return policy_class(kind).from_pretrained(ckpt_dir)
