"""TCN hyper-parameters (``policies/tcn.toml``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from mimic.config import require


@dataclass(frozen=True)
class TcnConfig:
    """Multi-view Time-Contrastive Network (Sermanet et al. 2018; thesis §4.2.2.1, eq. 4.1)."""

    backbone: Literal["small", "inception"] = "small"  # small CNN from scratch, or InceptionV3 to Mixed_5d
    image_size: int = 64  # square input size in pixels (frames are resized; inception needs >= 75)
    embed_dim: int = 32  # embedding size (thesis: 32)
    keypoints: int = 32  # channels of the last conv layer = learned spatial-softmax keypoints
    l2_normalize: bool = True  # unit-norm embeddings (the TCN reference code's default)
    margin: float = 0.2  # triplet margin α of eq. 4.1 (in squared-distance units)
    negative_gap_s: float = 1.0  # a negative is at least this far in time from the anchor (thesis: 1 s)
    batch_size: int = 32  # triplets per step
    steps: int = 1500  # optimiser steps
    lr: float = 1e-3  # Adam learning rate
    weight_decay: float = 1e-5  # Adam weight decay
    frame_stride: int = 2  # keep every n-th video frame (memory; neighbours are near-duplicates)
    val_fraction: float = 0.2  # share of demonstrators held out for the alignment metric
    align_k: int = 3  # alignment tolerance ±k (kept) frames
    freeze_backbone: bool = True  # keep pretrained InceptionV3 weights fixed (train the head only)
    seed: int = 0  # data split, sampling and initialisation seed
    # Views the triplets are drawn from: views[0] is the anchor view (the human's third-person video),
    # positives and negatives come from the others (one drawn per triplet). "first_person" is the
    # human's head camera; "robot_first_person" the robot's tool camera during method 1's execution
    # of the same take (time-aligned with the human's video; docs/mop_rl.md, "A third view").
    views: list[str] = field(default_factory=lambda: ["third_person", "first_person"])
    # Spatial negatives (beyond the thesis): the probability that a triplet whose positive is the robot
    # view takes its negative from the robot's view at the same instant along method 1's path moved by
    # a constant offset instead of a frame >= negative_gap_s away. Needs robot_first_person in views;
    # 0: time negatives only (the thesis).
    spatial_negatives: float = 0.0
    # The offsets' sizes (m): each size gives four runs, moved forward, back, left and right
    # (mimic.policies.tcn.robot_views.offsets_m); one of all the runs is drawn per spatial negative.
    spatial_offsets_m: list[float] = field(default_factory=lambda: [0.15])
    # Weight of a pull term added to the triplet loss: positive_weight * mean ||f(a) - f(p)||^2. The
    # hinge stops pulling a positive once it is `margin` nearer than its negative; the reward compares
    # the robot's embedding with the human's directly, so their remaining distance is cost. 0: eq. 4.1.
    positive_weight: float = 0.0

    def __post_init__(self) -> None:
        require(
            self.backbone in ("small", "inception"),
            f"backbone must be 'small' or 'inception', got {self.backbone!r}",
        )
        require(16 <= self.image_size <= 299, f"image_size must be in 16..299, got {self.image_size}")
        require(
            self.backbone != "inception" or self.image_size >= 75,
            "the inception backbone needs image_size >= 75",
        )
        require(self.embed_dim >= 2, f"embed_dim must be >= 2, got {self.embed_dim}")
        require(self.keypoints >= 1, f"keypoints must be >= 1, got {self.keypoints}")
        require(self.margin > 0, f"margin must be > 0, got {self.margin}")
        require(self.negative_gap_s > 0, f"negative_gap_s must be > 0, got {self.negative_gap_s}")
        require(self.batch_size >= 1 and self.steps >= 1, "batch_size and steps must be >= 1")
        require(self.lr > 0, f"lr must be > 0, got {self.lr}")
        require(self.frame_stride >= 1, f"frame_stride must be >= 1, got {self.frame_stride}")
        require(0 < self.val_fraction < 1, f"val_fraction must be in (0, 1), got {self.val_fraction}")
        require(self.align_k >= 0, f"align_k must be >= 0, got {self.align_k}")
        views = list(self.views)
        require(
            len(views) >= 2 and views[0] == "third_person" and len(set(views)) == len(views)
            and all(v in VIEWS for v in views),
            f"views must be 'third_person' followed by one or more distinct views of {list(VIEWS[1:])}, "
            f"got {views}",
        )  # fmt: skip
        require(
            0.0 <= self.spatial_negatives <= 1.0,
            f"spatial_negatives must be in [0, 1], got {self.spatial_negatives}",
        )
        require(
            self.spatial_negatives == 0.0 or "robot_first_person" in views,
            "spatial_negatives > 0 needs robot_first_person in views (the offset runs are robot views)",
        )
        sizes = list(self.spatial_offsets_m)
        require(
            len(sizes) >= 1 and len(set(sizes)) == len(sizes)
            and all(isinstance(m, (int, float)) and math.isfinite(m) and 0 < m <= 0.5 for m in sizes),
            f"spatial_offsets_m must be distinct sizes in (0, 0.5] m, got {sizes}",
        )  # fmt: skip
        require(
            math.isfinite(self.positive_weight) and self.positive_weight >= 0,
            f"positive_weight must be a finite number >= 0, got {self.positive_weight}",
        )


VIEWS = ("third_person", "first_person", "robot_first_person")  # the views a TCN can be trained on
