"""What the plug-in's configs and policies share: feature checks and the weights' hash."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, Protocol

from lerobot.configs.types import PolicyFeature
from torch import Tensor

from mimic.policies.checkpoint import TENSORS_FILE, check_hash, file_sha256


def require_feature(
    features: Mapping[str, PolicyFeature] | None, key: str, shape: tuple[int, ...], policy_type: str
) -> None:
    """Raise a ``ValueError`` naming ``key`` unless ``features[key]`` has ``shape``."""
    have = dict(features or {})
    if key not in have:
        raise ValueError(
            f"policy type {policy_type!r} needs the feature {key!r} of shape {list(shape)}; the dataset "
            f"has: {', '.join(sorted(have)) or '(none)'}"
        )
    if tuple(have[key].shape) != shape:
        raise ValueError(
            f"policy type {policy_type!r}: feature {key!r} has shape {list(have[key].shape)}, expected {list(shape)}"
        )


class HashedWeights:
    """Mixin for a ``PreTrainedPolicy``: record ``model.safetensors``' SHA-256 in ``config.json``
    (``model_sha256``) at save and refuse a file whose hash differs at load, as mimic's own
    checkpoints do. The config class declares ``model_sha256: str | None``."""

    config: _HasHash

    def _save_pretrained(self, save_directory: Path, state_dict: dict[str, Tensor] | None = None) -> None:
        super()._save_pretrained(save_directory, state_dict=state_dict)  # type: ignore[misc]  # PreTrainedPolicy's
        self.config.model_sha256 = file_sha256(save_directory / TENSORS_FILE)
        self.config._save_pretrained(save_directory)  # config.json again, now with the hash

    @classmethod
    def _load_as_safetensor(cls, model: Any, model_file: str, map_location: str, strict: bool) -> Any:
        check_hash(Path(model_file), model.config.model_sha256)
        return super()._load_as_safetensor(model, model_file, map_location, strict)  # type: ignore[misc]


class _HasHash(Protocol):
    model_sha256: str | None

    def _save_pretrained(self, save_directory: Path) -> None: ...
