"""The policy's model: ``observation.state`` → the arm's 7 joint angles, in any layout and target space.

A :class:`CorrespondenceMap` wraps a regressor (:mod:`.kernels`, :mod:`.mlp`) with what it was
trained on (``inputs``, ``target``, ``posture``, :mod:`.features`) and, for the task-space target,
the inverse kinematics that turns the predicted hand pose into joints:

* ``target = "joint"`` (the thesis): the regressor predicts the joints;
* ``target = "task"``: the regressor predicts the Baxter hand pose; the joints come from settled
  posture IK (:func:`mimic.robots.baxter_model.posture_ik`, pinocchio on robosuite's MJCF),
  warm-started from the previous frame's solution, with the nullspace pulled toward the posture
  prior — ``posture = "comfortable"``: the trainer's habitual posture
  (:data:`~mimic.robots.baxter_model.REST_RAD`); ``posture = "learned"`` (the *hybrid*): the joints a
  joint-space model of the same family predicts for the same input, so learning supplies the arm's
  style and IK guarantees the hand.

The no-oracle IK baselines (``ik-calibrated``, ``ik-average``: nothing learned) are maps too: the
controller's offset from the operator's shoulder, as a fraction of their reach, is reproduced from
Baxter's shoulder (:func:`~mimic.robots.baxter_model.hand_target_position`), its rotation away from
the neutral grip is applied to Baxter's neutral hand orientation, and the posture IK gives the
joints. ``ik-calibrated`` reads the operator's own calibration (arms out / arms down, Vive only:
``calibrated`` inputs); ``ik-average`` a fixed body, the mean calibration of the training
demonstrators.

The IK warm start is the map's only state: :meth:`CorrespondenceMap.reset` forgets it (a new
episode); a batch ``predict`` runs the rows in order, as a trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from mimic.data.kinds.vive_baxter import (
    CALIBRATION_NAMES,
    STATE_SLICES,
    neutral_controller_rotation,
    normalise_state,
)
from mimic.errors import CheckpointError
from mimic.policies.checkpoint import check_tensors
from mimic.policies.correspondence.base import dims_of
from mimic.policies.correspondence.config import IK_BASELINES, LEARNED, N_OUT
from mimic.policies.correspondence.features import N_ARM_IN, N_POSE, features_to_pose, input_features
from mimic.policies.correspondence.kernels import KernelExpansionModel, LinearModel
from mimic.policies.correspondence.mlp import EnsembleModel, MLPModel
from mimic.robots.baxter_model import (
    baxter_arm_geometry,
    baxter_kinematics,
    hand_target_position,
    joint_names,
    posture_ik,
    rest_q,
)


def regressor_from_checkpoint(
    name: str, params: dict[str, Any], t: dict[str, np.ndarray], where: object
) -> Any:
    """A regressor of family ``name`` from its params and tensors (shapes checked)."""
    if name == "linear":
        return LinearModel.from_checkpoint(name, params, t, where)
    if name == "mlp":
        if "members" in params:
            return EnsembleModel.from_checkpoint(name, params, t, where)
        return MLPModel.from_checkpoint(name, params, t, where)
    if name.startswith(("kernel-", "svr-")):
        return KernelExpansionModel.from_checkpoint(name, params, t, where)
    raise CheckpointError(f"{where}: unknown correspondence model {name!r}; known: {', '.join(LEARNED)}")


def _sub(t: dict[str, np.ndarray], prefix: str) -> dict[str, np.ndarray]:
    return {k[len(prefix) :]: v for k, v in t.items() if k.startswith(prefix)}


@dataclass
class CorrespondenceMap:
    """``predict(state (n, 14)) -> joints (n, 7)`` of one arm (module docstring)."""

    family: str  # a name of config.MODELS
    arm: str
    inputs: str  # "per-arm" / "both"
    target: str  # "task" / "joint"
    posture: str  # "comfortable" / "learned" (task target)
    regressor: Any | None  # None for the IK baselines
    label: str = ""  # the row name (config.CorrespondenceConfig.label)
    in_ref: np.ndarray | None = None  # (4,) per-arm: the controller's reference orientation (xyzw)
    out_ref: np.ndarray | None = None  # (4,) task: the hand's reference orientation (xyzw)
    prior: Any | None = None  # hybrid: the joint-space regressor whose prediction is the posture prior
    calibration: np.ndarray | None = None  # (5,) ik-average: the fixed body's calibration
    _q: np.ndarray | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        self.check()

    def __getattr__(self, attr: str) -> Any:
        """The thesis's layout (both controllers → joints, inputs as recorded) *is* its regressor: its
        attributes (``W``, ``depth``, ``predict_one_fast``, ...) are the map's. Any other layout has
        features and IK around the regressor, so nothing is passed through."""
        d = self.__dict__
        if not attr.startswith("_") and d.get("inputs") == "both" and d.get("target") == "joint":
            return getattr(d["regressor"], attr)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {attr!r}")

    @property
    def name(self) -> str:
        return self.label or self.family

    @property
    def info(self) -> dict[str, Any]:
        """The regressor's hyper-parameters and training record, with the map's layout."""
        reg = {} if self.regressor is None else self.regressor.params()
        return {**reg, "inputs": self.inputs, "target": self.target, "posture": self.posture}

    def check(self, where: object = "correspondence model") -> None:
        """The layout and target agree with the regressor's shapes (a clear error naming both)."""
        if self.target == "task" and self.posture not in ("comfortable", "learned"):
            raise CheckpointError(
                f"{where}: a task-space model needs an IK posture rule (comfortable or learned), got {self.posture!r}"
            )
        if self.posture == "learned" and self.target == "task" and self.prior is None:
            raise CheckpointError(f"{where}: a hybrid (posture 'learned') model needs its joint-space prior")
        if self.regressor is None:
            if self.family not in IK_BASELINES:
                raise CheckpointError(f"{where}: model {self.family!r} has no regressor")
            return
        n_in, n_out = _dims(self.regressor)
        want_in = 14 if self.inputs == "both" else N_ARM_IN
        want_out = N_OUT if self.target == "joint" else N_POSE
        if (n_in, n_out) != (want_in, want_out):
            have = (
                "both controllers"
                if n_in == 14
                else "one controller"
                if n_in == N_ARM_IN
                else f"{n_in} inputs"
            )
            tgt = "joints" if n_out == N_OUT else "a hand pose" if n_out == N_POSE else f"{n_out} outputs"
            raise CheckpointError(
                f"{where}: the model was trained on {have} → {tgt} ({n_in} → {n_out}); it is used as "
                f"inputs = {self.inputs!r}, target = {self.target!r} ({want_in} → {want_out})"
            )

    def reset(self) -> None:
        """Forget the IK warm start (a new episode)."""
        self._q = None

    def features(self, X: np.ndarray) -> np.ndarray:
        return input_features(X, self.inputs, self.arm, self.in_ref)

    def hand_targets(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Task target: hand positions ``(n, 3)`` and rotations ``(n, 3, 3)`` (Baxter base frame)."""
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        if self.regressor is not None:
            if self.out_ref is None:
                raise CheckpointError("a task-space model needs its reference orientation (tensor 'out_ref')")
            return features_to_pose(self.regressor.predict(self.features(X)), self.out_ref)
        Z = X if self.calibration is None else normalise_state(X, self.calibration)
        own = Z[:, STATE_SLICES[self.arm]]
        pos = hand_target_position(self.arm, own[:, :3])
        R_delta = Rotation.from_quat(own[:, 3:7]) * neutral_controller_rotation(self.arm).inv()
        R = R_delta * Rotation.from_matrix(baxter_arm_geometry(self.arm).R_hand0)
        return pos, R.as_matrix()

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Joints ``(n, 7)`` (or ``(7,)`` for one state); task target: IK row by row, warm-started."""
        X = np.asarray(X, dtype=np.float64)
        single = X.ndim == 1
        Xb = np.atleast_2d(X)
        if self.target == "joint":
            Y = np.atleast_2d(self.regressor.predict(self.features(Xb)))  # type: ignore[union-attr]
            return Y[0] if single else Y
        pos, R = self.hand_targets(Xb)
        priors = None if self.prior is None else np.atleast_2d(self.prior.predict(self.features(Xb)))
        kin = baxter_kinematics()
        idx = kin.joint_indices(joint_names(self.arm))
        out = np.empty((len(Xb), N_OUT))
        for i in range(len(Xb)):
            q_rest = rest_q(self.arm) if priors is None else rest_q(self.arm, priors[i])
            start = q_rest if self._q is None else self._q
            res = posture_ik(self.arm, pin.SE3(R[i], pos[i]), start, q_rest)
            self._q = res.q_rad
            out[i] = res.q_rad[idx]
        return out[0] if single else out

    def tensors(self) -> dict[str, np.ndarray]:
        t: dict[str, np.ndarray] = {}
        if self.regressor is not None:
            t |= {f"reg.{k}": v for k, v in self.regressor.tensors().items()}
        if self.prior is not None:
            t |= {f"prior.{k}": v for k, v in self.prior.tensors().items()}
        for k in ("in_ref", "out_ref", "calibration"):
            if (v := getattr(self, k)) is not None:
                t[k] = np.asarray(v, dtype=np.float64)
        return t

    def params(self) -> dict[str, Any]:
        p: dict[str, Any] = {
            "map": {"arm": self.arm, "inputs": self.inputs, "target": self.target, "posture": self.posture,
                    "label": self.label},
        }  # fmt: skip
        if self.regressor is not None:
            p["regressor"] = self.regressor.params()
        if self.prior is not None:
            p["prior"] = self.prior.params()
        return p

    @classmethod
    def from_checkpoint(
        cls, name: str, p: dict[str, Any], t: dict[str, np.ndarray], where: object
    ) -> CorrespondenceMap:
        m = p["map"]
        reg = (
            None
            if name in IK_BASELINES
            else regressor_from_checkpoint(name, p.get("regressor", {}), _sub(t, "reg."), where)
        )
        prior = (
            regressor_from_checkpoint(name, p["prior"], _sub(t, "prior."), where) if "prior" in p else None
        )
        shapes = {"in_ref": (4,), "out_ref": (4,), "calibration": (len(CALIBRATION_NAMES),)}
        check_tensors(where, {k: t[k] for k in shapes if k in t}, {k: v for k, v in shapes.items() if k in t})
        out = cls(
            name, str(m["arm"]), str(m["inputs"]), str(m["target"]), str(m["posture"]), reg, str(m.get("label", "")),
            t.get("in_ref"), t.get("out_ref"), prior, t.get("calibration"),
        )  # fmt: skip
        out.check(where)
        return out


def _dims(reg: Any) -> tuple[int, int]:
    """``(n_in, n_out)`` of a regressor."""
    if isinstance(reg, LinearModel):
        return int(reg.W.shape[1]), int(reg.W.shape[0])
    if isinstance(reg, KernelExpansionModel):
        return int(reg.S.shape[1]), int(reg.A.shape[1])
    if isinstance(reg, MLPModel):
        return int(reg.W[0].shape[1]), int(reg.W[-1].shape[0])
    if isinstance(reg, EnsembleModel):
        return _dims(reg.members[0])
    return dims_of(reg.tensors(), type(reg).__name__)


def thesis_map(regressor: Any, family: str, arm: str) -> CorrespondenceMap:
    """A bare regressor as a map: its shapes say its layout (14 inputs: both controllers; 7 outputs:
    joints) — the form of every checkpoint written before the layouts existed."""
    n_in, n_out = _dims(regressor)
    inputs = "both" if n_in == 14 else "per-arm"
    target = "joint" if n_out == N_OUT else "task"
    return CorrespondenceMap(family, arm, inputs, target, "comfortable", regressor, family)
