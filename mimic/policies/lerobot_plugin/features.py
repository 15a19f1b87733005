"""Feature checks shared by the plug-in's configs."""

from __future__ import annotations

from collections.abc import Mapping

from lerobot.configs.types import PolicyFeature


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
