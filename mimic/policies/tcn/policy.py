"""The TCN as a policy kind (type ``tcn``): the same save/load contract, and batch embedding."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from mimic.policies.checkpoint import check_type, read_config
from mimic.policies.tcn.config import TcnConfig
from mimic.policies.tcn.embed import embed_frames, load_tcn, save_tcn
from mimic.policies.tcn.model import TCN


@dataclass
class TcnEmbedder:
    """A trained multi-view TCN (eval mode) with its provenance (held-out demonstrators, alignment)."""

    type: ClassVar[str] = "tcn"

    model: TCN
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def config(self) -> TcnConfig:
        return self.model.cfg

    def embed(self, frames: np.ndarray) -> np.ndarray:
        """(N, H, W, 3) uint8 frames → (N, embed_dim) float32 embeddings."""
        return embed_frames(self.model, frames)

    def save_pretrained(self, out_dir: str | Path) -> Path:
        return save_tcn(out_dir, self.model, self.extra)

    @classmethod
    def from_pretrained(cls, ckpt_dir: str | Path) -> TcnEmbedder:
        check_type(ckpt_dir, (cls.type,))
        return cls(load_tcn(ckpt_dir), dict(read_config(ckpt_dir)["extra"]))
