"""Arrays of a ``vive-baxter`` dataset for the correspondence models, and the demonstrator splits.

``load_correspondence(root)`` reads the LeRobot dataset once (through ``lerobot``) into numpy:
``X`` = ``observation.state`` (n, 14), ``Y`` = ``action`` (n, 7), ``eef`` (n, 7), the demonstrator
id, the arm (the episode task) and the episode index of every frame, and where the dataset has them
the calibration (``observation.calibration``) and the controlling controller's position
(``observation.vive.<arm>``). :func:`prepare` turns that into a model's training/test pairs for its
config: body-normalised inputs (``calibrated``) and lag-aligned pairs (``align_lag``). Splits are by demonstrator
(thesis §2.4.3): one is withheld for the offline experiment, leave-one-demonstrator-out
cross-validation runs on the rest; :func:`loocv_folds` never puts a demonstrator on both sides.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mimic.data.io import load_dataset, read_info
from mimic.data.kinds.vive_baxter import (
    CALIBRATION,
    HANDS,
    REQUIRED,
    align_pairs,
    estimate_lag,
    normalise_state,
    read_columns,
)
from mimic.errors import DatasetError, UnknownNameError
from mimic.policies.correspondence.config import IK_BASELINES, CorrespondenceConfig

__all__ = ["CALIBRATION", "HANDS", "REQUIRED", "CorrespondenceData", "load_correspondence", "prepare"]


@dataclass(frozen=True)
class CorrespondenceData:
    """Per-frame arrays of one dataset (all arms)."""

    X: np.ndarray  # (n, 14) controllers relative to the headset (observation.state)
    Y: np.ndarray  # (n, 7) arm joint angles (rad)
    eef: np.ndarray  # (n, 7) FK hand pose of Y
    demonstrator: np.ndarray  # (n,) int
    arm: np.ndarray  # (n,) str, "right" / "left"
    episode: np.ndarray  # (n,) int
    root: Path
    calibration: np.ndarray | None = None  # (n, 5) observation.calibration, if recorded
    hand_pos: np.ndarray | None = None  # (n, 3) the frame's controlling controller (room frame), if recorded
    fps: float = 40.0

    def select(self, mask: np.ndarray) -> CorrespondenceData:
        def sub(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else a[mask]

        return CorrespondenceData(
            self.X[mask],
            self.Y[mask],
            self.eef[mask],
            self.demonstrator[mask],
            self.arm[mask],
            self.episode[mask],
            self.root,
            sub(self.calibration),
            sub(self.hand_pos),
            self.fps,
        )

    def for_arm(self, arm: str) -> CorrespondenceData:
        if arm not in set(self.arm.tolist()):
            raise UnknownNameError(f"arm in {self.root}", arm, sorted(set(self.arm.tolist())))
        return self.select(self.arm == arm)

    def demonstrators(self) -> list[int]:
        return sorted({int(d) for d in self.demonstrator})


def load_correspondence(root: str | Path) -> CorrespondenceData:
    """Read a ``vive-baxter`` dataset (LeRobot v3) into arrays; clear errors for anything else."""

    root = Path(root)
    cols = set(load_dataset(root).hf_dataset.column_names)
    missing = [k for k in REQUIRED if k not in cols]
    if missing:
        raise DatasetError(f"{root}: not a vive-baxter dataset, features missing: {', '.join(missing)}")
    optional = tuple(k for k in (CALIBRATION, *HANDS) if k in cols)
    c = read_columns(root, (*REQUIRED, *optional))
    arm = c["task"]
    hand = None
    if all(k in cols for k in HANDS):
        hand = np.where((arm == "left")[:, None], c[HANDS[0]][:, :3], c[HANDS[1]][:, :3]).astype(np.float64)
    return CorrespondenceData(
        X=c["observation.state"].astype(np.float64),
        Y=c["action"].astype(np.float64),
        eef=c["observation.eef"].astype(np.float64),
        demonstrator=c["demonstrator"].reshape(-1).astype(int),
        arm=arm,
        episode=c["episode_index"],
        root=root,
        calibration=c[CALIBRATION].astype(np.float64) if CALIBRATION in c else None,
        hand_pos=hand,
        fps=float(read_info(root)["fps"]),
    )


def require_columns(data: CorrespondenceData, cfg: CorrespondenceConfig, what: str) -> None:
    """A clear error when ``data`` lacks what ``cfg``'s options need (``what`` names the model or option)."""
    problems = []
    if cfg.calibrated and data.calibration is None:
        problems.append(f"{what} uses calibrated inputs (--calibrated), which need the column {CALIBRATION}")
    elif cfg.model in IK_BASELINES and data.calibration is None:
        problems.append(
            f"{what} is IK on a body from the Vive calibration, which needs the column {CALIBRATION}"
        )
    if cfg.align_lag and data.hand_pos is None:
        problems.append(
            f"{what} aligns pairs by the trainer lag (--align-lag), which needs the columns {', '.join(HANDS)}"
        )
    if problems:
        raise DatasetError(
            f"{data.root}: " + "; ".join(problems) + " (absent: the dataset was recorded without them; "
            "record it again with this mimic)"
        )


def prepare(
    data: CorrespondenceData, cfg: CorrespondenceConfig, what: str = "this model"
) -> tuple[CorrespondenceData, dict[int, float]]:
    """The pairs a model with ``cfg`` trains and is tested on, and the lag estimated per episode (s).

    ``align_lag``: per episode, ``Y`` and ``eef`` at ``t + τ̂`` (``τ̂`` from
    :func:`~mimic.sources.vive_lag.estimate_lag` on the episode's controller and end-effector tracks;
    the episode's last ``τ̂`` seconds are dropped). ``calibrated``: ``X`` body-normalised
    (:func:`~mimic.sources.vive_calibration.normalise_state`).
    """
    require_columns(data, cfg, what)
    lags: dict[int, float] = {}
    if cfg.align_lag:
        hand = np.asarray(data.hand_pos)  # present: require_columns checked it
        keep = np.zeros(len(data.X), dtype=bool)
        Y, eef = data.Y.copy(), data.eef.copy()
        for e in np.unique(data.episode):
            idx = np.flatnonzero(data.episode == e)
            lags[int(e)] = tau = estimate_lag(hand[idx], data.eef[idx, :3], data.fps)
            Ya, m = align_pairs(np.concatenate([data.Y[idx], data.eef[idx]], axis=1), tau, data.fps)
            Y[idx[:m]], eef[idx[:m]] = Ya[:, :7], Ya[:, 7:]
            keep[idx[:m]] = True
        data = dataclasses.replace(data, Y=Y, eef=eef).select(keep)
    if cfg.calibrated:
        data = dataclasses.replace(data, X=model_inputs(cfg, data.X, data.calibration))
    return data, lags


def model_inputs(cfg: CorrespondenceConfig, state: np.ndarray, calibration: np.ndarray | None) -> np.ndarray:
    """What a model with ``cfg`` takes: ``observation.state`` as is, or body-normalised when ``calibrated``."""
    if not cfg.calibrated:
        return state
    if calibration is None:
        raise DatasetError(f"a --calibrated model needs {CALIBRATION} with every state; none was given")
    return normalise_state(state, calibration)


def withheld_demonstrator(demonstrators: list[int], seed: int) -> int:
    """The demonstrator withheld for the offline experiment ("randomly withheld", §2.4.3)."""
    if len(demonstrators) < 3:
        raise DatasetError(
            f"the protocol needs at least 3 demonstrators (1 withheld + 2 for LOOCV), got {demonstrators}"
        )
    return int(np.random.default_rng(seed).choice(demonstrators))


def loocv_folds(demonstrators: list[int], max_folds: int | None = None) -> Iterator[tuple[list[int], int]]:
    """Leave-one-demonstrator-out folds ``(train ids, test id)`` (at most ``max_folds``)."""
    ids = sorted(demonstrators)
    for k, test in enumerate(ids):
        if max_folds is not None and k >= max_folds:
            return
        yield [d for d in ids if d != test], test
