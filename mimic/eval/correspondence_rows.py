"""The rows of Tables I–III beyond the thesis: layouts, target spaces, IK baselines and the oracle.

A row is a model family with a *variant* (:data:`VARIANTS`) or a baseline (:data:`BASELINES`):

* ``task`` — the arm's own controller → the Baxter hand pose, joints by comfortable-posture IK (the
  default of ``mimic train correspondence``); ``hybrid`` — the same with the joint-space model's
  prediction as the IK's posture prior; ``joint`` — own controller → joints; ``2c-joint`` — both
  controllers → joints (the thesis); ``2c-task`` — both controllers → hand pose;
* ``ik-calibrated`` — IK on the body estimated from the operator's own calibration poses (Vive
  only); ``ik-average`` — IK on a fixed average body (the training demonstrators' mean calibration);
  ``oracle`` — IK on the operator's *true* body (the generator's own map, no lag or noise of the
  trainer: what no deployed system has, labelled so).

Each row is fit on the training folds like any model and scored on the same pairs; the oracle is
built from the test demonstrator's recorded body (episode metadata, the generator's truth).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from mimic.data.kinds.vive_baxter import STATE_SLICES, normalise_state
from mimic.data.spec import read_episode_meta
from mimic.errors import DatasetError
from mimic.policies.correspondence.config import CorrespondenceConfig
from mimic.policies.correspondence.data import CorrespondenceData
from mimic.policies.correspondence.train import Variant
from mimic.policies.runtime import load_recipe
from mimic.resources import resources_root
from mimic.robots.baxter_model import baxter_kinematics, joint_names, rest_q
from mimic.sources import vive_body as vb
from mimic.sources.vive_trainer import WorkspaceMap, true_ik

VARIANTS: dict[str, dict[str, str]] = {
    "task": {"inputs": "per-arm", "target": "task", "posture": "comfortable"},
    "hybrid": {"inputs": "per-arm", "target": "task", "posture": "learned"},
    "joint": {"inputs": "per-arm", "target": "joint", "posture": "comfortable"},
    "2c-joint": {"inputs": "both", "target": "joint", "posture": "comfortable"},
    "2c-task": {"inputs": "both", "target": "task", "posture": "comfortable"},
}
DEFAULT_VARIANTS = ("task", "hybrid", "joint", "2c-joint")
BASELINES = ("ik-calibrated", "ik-average", "oracle")
ORACLE = "oracle"


def variant_config(cfg: CorrespondenceConfig, variant: str) -> CorrespondenceConfig:
    """``cfg`` (a family's recipe) with the layout of ``variant``."""
    return dataclasses.replace(cfg, **VARIANTS[variant])  # type: ignore[arg-type]


def baseline_config(name: str, arm: str, seed: int, align_lag: bool) -> CorrespondenceConfig:
    """The config of an IK baseline (``ik-calibrated`` reads the calibration; the oracle is not fit)."""
    model = "ik-calibrated" if name == ORACLE else name
    return CorrespondenceConfig(model=model, arm=arm, seed=seed, calibrated=model == "ik-calibrated",
                                align_lag=align_lag)  # fmt: skip


def true_bodies(root: Any) -> dict[int, vb.OperatorBody]:
    """Each demonstrator's true body from the episode metadata (the generator's truth)."""
    out: dict[int, vb.OperatorBody] = {}
    for m in read_episode_meta(root):
        if "body" not in m or "demonstrator" not in m:
            continue
        b = {k: v for k, v in m["body"].items() if k != "reach_m"}
        b["standing_xy_m"] = tuple(b["standing_xy_m"])
        out[int(m["demonstrator"])] = vb.OperatorBody(**b)
    return out


@dataclasses.dataclass
class OracleMap:
    """``predict(state) -> joints`` through the operator's true body (the true-IK oracle of the
    teleoperation, :func:`mimic.teleop.pick_place.true_ik_policy`, on recorded states): the controller
    pose back in the body frame with the headset where it sits in a still head, the generator's
    workspace map and the trainer's posture IK, warm-started."""

    body: vb.OperatorBody
    arm: str
    name: str = ORACLE
    _q: np.ndarray | None = None

    def reset(self) -> None:
        self._q = None

    def predict(self, X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=np.float64)
        single = X.ndim == 1
        b = self.body
        head_b = b.neck_b() + np.array([vb.HEADSET_FORWARD_M, 0.0, b.eye_above_chin_m])
        _, R0 = b.T_world_body()
        wmap = WorkspaceMap(b, self.arm)
        idx = baxter_kinematics().joint_indices(joint_names(self.arm))
        out = []
        for s in np.atleast_2d(X):
            own = s[STATE_SLICES[self.arm]]
            p_b = head_b + R0.inv().apply(own[:3])
            rv_b = (R0.inv() * Rotation.from_quat(own[3:7])).as_rotvec()
            self._q = true_ik(self.arm, wmap, p_b, rv_b, rest_q(self.arm) if self._q is None else self._q)
            out.append(self._q[idx])
        Y = np.asarray(out)
        return Y[0] if single else Y


def oracle_for(data: CorrespondenceData, demonstrator: int, arm: str) -> OracleMap:
    bodies = true_bodies(data.root)
    if demonstrator not in bodies:
        raise DatasetError(
            f"{data.root}: the oracle row needs demonstrator {demonstrator}'s true body in the episode "
            "metadata (recorded by mimic record vive-baxter); leave 'oracle' out of --baselines"
        )
    return OracleMap(bodies[demonstrator], arm)


def state_predictor(model: Any, calibrated: bool, calibration: np.ndarray | None) -> Any:
    """``state (14,) -> joints (7,)`` of ``model`` on *raw* states (a calibrated model normalises them
    with the test demonstrator's calibration first)."""
    if calibrated:
        cal = np.asarray(calibration)
        return lambda s: model.predict(normalise_state(s, cal))
    return model.predict


def model_config(
    model: str, arm: str, seed: int, config_dir: Path | None, variant: Variant | None = None
) -> CorrespondenceConfig:
    """``config_dir/correspondence-<model>.toml`` if it exists (else defaults), or mimic's shipped one
    when ``config_dir`` is None; model/arm/seed (and the ``calibrated`` / ``align_lag`` options in
    ``variant``) set."""

    name = f"correspondence-{model}.toml"
    default: str | Path | None = config_dir / name if config_dir else f"policies/{name}"
    if isinstance(default, str) and not (resources_root() / default).is_file():
        default = None  # a model without a shipped recipe uses the built-in defaults
    over = {"model": model, "arm": arm, "seed": seed, **(variant or {})}
    return load_recipe(CorrespondenceConfig, None, over, default=default)
