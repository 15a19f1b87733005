"""The policy contract every mimic policy kind follows, and the observation helpers they share.

A *policy kind* is a class with

* ``type`` — its name in ``config.json`` (``"correspondence"``, ``"pilqr"``, ...), by which
  :func:`mimic.policies.load_policy` finds the class again;
* ``config`` — its typed, frozen dataclass config (saved in the checkpoint);
* ``save_pretrained(dir)`` / ``from_pretrained(dir)`` — ``dir/config.json`` (with the ``"type"``
  field) and ``dir/model.safetensors``, written and checked by :mod:`mimic.policies.checkpoint`
  (never pickle).

*Action policies* (:class:`ActionPolicy`: correspondence, PILQR, tracking + IK) also have
``reset()`` (call it at the start of every episode) and ``select_action(observation)``: the
observation is a LeRobot-format dict, the dataset's feature keys (``"observation.state"``, ...) to
batched tensors ``(B, *shape)``; the result is the batched action ``(B, action_dim)`` (float32,
on the device of the observation). The *goal predictor* (:class:`GoalPolicy`) has ``reset()`` and
``update(observation) -> posterior (B, G)``.

A missing feature key or a wrongly shaped one raises :class:`~mimic.errors.ObservationError`
naming the key, the shape and the policy type.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import ClassVar, Protocol, Self, runtime_checkable

import numpy as np
import torch

from mimic.errors import ObservationError


@runtime_checkable
class Policy(Protocol):
    """Save/load by type: what every policy kind has."""

    type: ClassVar[str]  # the "type" of its config.json

    def save_pretrained(self, out_dir: str | Path) -> Path:
        """Write ``out_dir/config.json`` + ``out_dir/model.safetensors``; return ``out_dir``."""
        ...

    @classmethod
    def from_pretrained(cls, ckpt_dir: str | Path) -> Self:
        """Load a folder written by :meth:`save_pretrained` (type, tensors and hash checked)."""
        ...


@runtime_checkable
class ActionPolicy(Policy, Protocol):
    """A policy that acts: batched LeRobot observations in, batched actions out."""

    input_features: ClassVar[tuple[str, ...]]  # observation keys select_action reads

    def reset(self) -> None:
        """Forget the episode so far (time step, filters); call before every episode."""
        ...

    def select_action(self, observation: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """``(B, action_dim)`` float32 action for a batch of observations ``key -> (B, *shape)``."""
        ...


@runtime_checkable
class GoalPolicy(Policy, Protocol):
    """A goal predictor: observations in, a posterior over the candidate goals out."""

    input_features: ClassVar[tuple[str, ...]]

    def reset(self) -> None:
        """Start a new trajectory (the posterior returns to the prior)."""
        ...

    def update(self, observation: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """Add one observation per batch element; return ``P(g | s_{0:t})`` as ``(B, G)``."""
        ...


def observation_array(
    observation: Mapping[str, torch.Tensor], key: str, shape: tuple[int, ...], policy_type: str
) -> np.ndarray:
    """``observation[key]`` as a float64 ``(B, *shape)`` numpy array (a single unbatched sample
    ``shape`` is accepted as ``B = 1``); a missing key or another shape raises one
    :class:`ObservationError` that names the key, what was given and the policy type."""
    if key not in observation:
        have = ", ".join(sorted(observation)) or "(none)"
        raise ObservationError(
            f"policy type {policy_type!r}: observation has no feature {key!r} (expected shape "
            f"(B, {', '.join(map(str, shape))})); it has: {have}"
        )
    value = observation[key]
    arr = value.detach().cpu().numpy() if isinstance(value, torch.Tensor) else np.asarray(value)
    if arr.shape == shape:
        arr = arr[None]
    if arr.ndim != len(shape) + 1 or arr.shape[1:] != shape:
        raise ObservationError(
            f"policy type {policy_type!r}: feature {key!r} has shape {list(arr.shape)}, expected "
            f"(B, {', '.join(map(str, shape))})"
        )
    return arr.astype(np.float64)


def as_action(action: np.ndarray, like: Mapping[str, torch.Tensor]) -> torch.Tensor:
    """A ``(B, dim)`` float32 tensor on the device of the observation's tensors."""
    device = next((v.device for v in like.values() if isinstance(v, torch.Tensor)), torch.device("cpu"))
    return torch.as_tensor(np.asarray(action, dtype=np.float32), device=device)
