"""``mimic teleop pick-place --record DIR``: the teleoperation trials as a ``pick-place`` LeRobot dataset.

Every trial (each policy row × operator × trial, failed ones too) becomes one episode, written by the
recorder (:class:`~mimic.data.recorder.Recorder`: crash-safe, a checkpoint after every episode,
``--resume`` to append) in the layout ``mimic record pick-place`` writes: kind ``pick-place``, the
features of ``mimic/BaxterPickPlace-v0`` (:func:`mimic.envs.pick_place.features`: the 17-value state,
both hand poses, the cameras, optionally the box in ``observation.environment_state``) and its
action (7 right-arm joint targets and the gripper command), so ``mimic dataset validate`` and
``mimic replay --mode kinematic`` take it, and a policy trained on it runs in
``lerobot-eval --env.type=mimic_pick_place``.

**Frames.** The trial runs at the Vive's ``VIVE_HZ`` (100 Hz); the dataset has ``fps`` = 20 Hz, the
env's rate, so every ``m = VIVE_HZ / fps`` = 5 Vive frames one frame is stored: its observation is
the scene at Vive frame ``t·m``, before that frame's command; its action is the right arm's joint
command (after the One Euro filter and Baxter's speed limits) and the gripper command as they stand
after Vive frame ``t·m + m − 1``, i.e. where the command has got to when the next frame is
observed — what one env step of ``1 / fps`` s is given. The last ``< m`` Vive frames of a trial (an
interval with no next observation) are not stored.

**Episode metadata** (``meta/mimic_episodes.jsonl``): the trial's outcome as Table IV counts it (the
:class:`~mimic.teleop.pick_place_report.TrialResult`: ``policy``, ``operator``, ``trial``,
``success``, ``cause`` of a failure, ``time_s``, ``box_error_m``, retries, phases), its ``seed``
(the layout), the layout ``A_m`` / ``B_m`` and the simulator state at the first frame
(``initial_state``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from mimic.config import require, to_dict
from mimic.data.kinds.pick_place import KIND, TASK
from mimic.data.recorder import Recorder
from mimic.data.spec import DatasetSpec
from mimic.envs.base import to_features
from mimic.envs.pick_place import features, observe
from mimic.errors import UnknownNameError
from mimic.robots import baxter_pick_place as scene
from mimic.robots.baxter import BaxterAdapter
from mimic.teleop.pick_place_report import TrialResult
from mimic.teleop.pick_place_trial import VIVE_HZ

SOURCE = "mimic teleop pick-place"  # meta/mimic.json "source": what wrote the episodes


@dataclass(frozen=True)
class TrialDatasetConfig:
    """What the trials' dataset stores (the options ``--record-*``)."""

    fps: int = 20  # frames per second: the env's control rate; a whole divisor of VIVE_HZ
    cameras: tuple[str, ...] = (scene.VIEW_CAMERA,)  # cameras stored as observation.images.<name>
    image_size: int = 96  # square image side (pixels)
    box_state: bool = False  # also store the box centre as observation.environment_state (x, y, z; m)

    def __post_init__(self) -> None:
        every = VIVE_HZ / self.fps if self.fps > 0 else 0.0
        require(
            every >= 1 and abs(every - round(every)) < 1e-9,
            f"fps must divide the Vive rate {VIVE_HZ:g} Hz, got {self.fps}",
        )
        require(
            len(self.cameras) >= 1 or self.box_state,
            "--record-no-cameras needs --record-box-state (a policy must see the box)",
        )
        require(
            16 <= self.image_size <= 512, f"--record-image-size must be in 16..512, got {self.image_size}"
        )

    @property
    def every(self) -> int:
        """Vive frames per dataset frame."""
        return round(VIVE_HZ / self.fps)


def trial_spec(config: TrialDatasetConfig) -> DatasetSpec:
    """The dataset spec of the trials: the env's features, the trial adapter's ``serialize()`` (100 Hz)."""
    layout = scene.sample_layout(np.random.default_rng(0))  # the model does not depend on the layout
    adapter = BaxterAdapter(scene=scene.pick_place_scene(layout), control_freq_hz=VIVE_HZ)
    try:
        for cam in config.cameras:
            if cam not in adapter.cameras():
                raise UnknownNameError("camera (--record-camera)", cam, adapter.cameras())
        feats = features(adapter, config.cameras, config.image_size, config.box_state)
        meta = {**adapter.serialize(), "config": to_dict(config), "source": SOURCE}
        return DatasetSpec(KIND, config.fps, feats, robot=adapter.name, meta=meta)
    finally:
        adapter.close()


class TrialFrames:
    """One trial's frames, sampled from the Vive loop (module docstring) into the recorder.

    :func:`~mimic.teleop.pick_place_trial.run_trial` calls :meth:`begin` when the clock starts,
    :meth:`before` before Vive frame ``k``'s command and :meth:`after` after it.
    """

    def __init__(self, rec: Recorder, config: TrialDatasetConfig) -> None:
        self.rec, self.config = rec, config
        self.adapter: BaxterAdapter | None = None
        self.B_m = np.zeros(3)
        self.meta: dict[str, Any] = {}
        self.frames = 0
        self._obs: dict[str, np.ndarray] | None = None

    def begin(self, adapter: BaxterAdapter, layout: scene.PickPlaceLayout, seed: int) -> None:
        self.adapter, self.B_m = adapter, layout.B_m
        self.meta = {
            "seed": int(seed),
            "A_m": layout.A_m.tolist(),
            "B_m": layout.B_m.tolist(),
            "initial_state": adapter.get_state().tolist(),
        }

    def before(self, k: int) -> None:
        if k % self.config.every == 0 and self.adapter is not None:
            c = self.config
            self._obs = to_features(observe(self.adapter, self.B_m, c.cameras, c.image_size, c.box_state))

    def after(self, k: int, q_right_rad: np.ndarray, gripper: float) -> None:
        if k % self.config.every != self.config.every - 1 or self._obs is None:
            return
        action = np.append(q_right_rad, gripper).astype(np.float32)
        self.rec.add_frame({**self._obs, "action": action, "task": TASK})
        self._obs, self.frames = None, self.frames + 1


class TrialDataset:
    """The dataset of ``--record DIR``: opened before the trials (a refused DIR stops the command)."""

    def __init__(self, root: Path, config: TrialDatasetConfig, resume: bool = False) -> None:
        self.root, self.config = Path(root), config
        self.rec = Recorder(self.root, trial_spec(config), resume=resume)
        self.saved = 0

    def frames(self) -> TrialFrames:
        """A fresh frame sampler for the next trial."""
        return TrialFrames(self.rec, self.config)

    def save(self, frames: TrialFrames, result: TrialResult) -> int:
        """The trial as one episode with its outcome; its index."""
        index = self.rec.save_episode({**asdict(result), **frames.meta})
        self.saved += 1
        return index

    @property
    def num_episodes(self) -> int:
        return self.rec.num_episodes

    def __enter__(self) -> TrialDataset:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.rec.__exit__(exc_type, exc, tb)
