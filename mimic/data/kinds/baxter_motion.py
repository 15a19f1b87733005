"""The ``baxter-motion`` kind: smooth random joint-space motions of both Baxter arms.

Frame ``t`` holds the state observed *before* action ``t`` is applied (LeRobot convention):
``observation.state`` = ``[<joint>.pos (14), <joint>.vel (14)]``, ``observation.eef.right|left`` =
world poses of the hands (``<arm>_hand.x .. .qz``, 7 each), ``action`` = joint targets (14, one per
joint name), optional ``observation.images.<camera>`` square RGB images. Written by
:mod:`mimic.sources.baxter_motion`; read by ``mimic replay`` and the benches.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from mimic.data.spec import image, pose_names, vector
from mimic.robots.baxter_model import ARMS  # Baxter's arms, in the order of its joints

KIND = "baxter-motion"
TASK = "random smooth joint-space motion of both arms"
STATE = "observation.state"
ACTION = "action"


def eef_key(arm: str) -> str:
    """The feature of ``arm``'s end-effector pose."""
    return f"observation.eef.{arm}"


__all__ = ["ACTION", "ARMS", "KIND", "STATE", "TASK", "camera_key", "eef_key", "features", "state_names"]


def camera_key(camera: str) -> str:
    return f"observation.images.{camera}"


def state_names(joint_names: Sequence[str]) -> list[str]:
    """``observation.state``'s names: every joint's position, then every joint's velocity."""
    return [f"{n}.pos" for n in joint_names] + [f"{n}.vel" for n in joint_names]


def features(joint_names: Sequence[str], cameras: Sequence[str], size: int) -> dict[str, dict[str, Any]]:
    """The LeRobot features of the kind (every dimension named)."""
    feats = {
        STATE: vector(state_names(joint_names)),
        ACTION: vector(list(joint_names)),
        **{eef_key(arm): vector(pose_names(f"{arm}_hand.")) for arm in ARMS},
    }
    for cam in cameras:
        feats[camera_key(cam)] = image(size, size)
    return feats
