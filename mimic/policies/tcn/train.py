"""``mimic train tcn``: multi-view triplet training of the Time-Contrastive Network.

Each step draws ``batch_size`` triplets (anchor = third-person frame, positive = first-person frame
at the same time, negative = first-person frame ≥ 1 s away), minimises the eq. 4.1 hinge with Adam
and logs ``train/loss`` (and the fraction of triplets still violating the margin,
``train/active``). At the end the cross-view alignment accuracy on held-out demonstrators is
measured against chance and stored with the checkpoint.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from mimic.config import to_dict
from mimic.errors import ConfigError
from mimic.policies import runtime
from mimic.policies.tcn.config import TcnConfig
from mimic.policies.tcn.data import Take, TripletSampler, load_takes, split_by_demonstrator, to_tensor
from mimic.policies.tcn.embed import takes_alignment
from mimic.policies.tcn.model import TCN, triplet_loss
from mimic.policies.tcn.policy import TcnEmbedder
from mimic.policies.tcn.robot_views import robot_views, with_robot_views

DEFAULT_CONFIG = "policies/tcn.toml"  # shipped with mimic (mimic.resources)


def train_tcn(
    takes: list[Take],
    cfg: TcnConfig,
    backbone_weights: str | Path | None = None,
    on_step: Callable[[int, float, float], None] | None = None,
    progress: bool = True,
) -> tuple[TCN, list[float]]:
    """Train a TCN on ``takes``; returns the model (eval mode) and the loss per step."""
    torch.manual_seed(cfg.seed)
    model = TCN(cfg, backbone_weights)
    params = [p for p in model.parameters() if p.requires_grad]
    opt = torch.optim.Adam(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
    sampler = TripletSampler(takes, cfg.negative_gap_s, cfg.seed, list(cfg.views[1:]), cfg.spatial_negatives)
    losses: list[float] = []
    model.train()
    bar = tqdm(range(cfg.steps), desc="tcn", unit="step", disable=not progress)
    for step in bar:
        a, p, n = sampler.sample(cfg.batch_size)
        f = model(to_tensor(np.concatenate([a, p, n])))
        fa, fp, fn = f.split(cfg.batch_size)
        loss = triplet_loss(fa, fp, fn, cfg.margin, cfg.positive_weight)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
        with torch.no_grad():
            active = float(
                ((fa - fp).pow(2).sum(1) - (fa - fn).pow(2).sum(1) + cfg.margin > 0).float().mean()
            )
        if on_step is not None:
            on_step(step, losses[-1], active)
        if step % 20 == 0:
            bar.set_postfix(loss=f"{np.mean(losses[-20:]):.4f}")
    return model.eval(), losses


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    parser.add_argument("--dataset", type=Path, required=True, help="mop-video dataset (two synced cameras)")
    runtime.add_out_argument(parser, "tcn")
    runtime.add_config_argument(parser, DEFAULT_CONFIG)
    parser.add_argument("--task", default=None, help="train on one motion only (e.g. scrub; default: all)")
    parser.add_argument("--steps", type=int, default=None, help="override the config's optimiser steps")
    parser.add_argument(
        "--backbone-weights",
        type=Path,
        default=None,
        help="InceptionV3 ImageNet weights (safetensors) → inception backbone",
    )
    parser.add_argument("--seed", type=int, default=None, help="override the config's seed")
    parser.add_argument(
        "--views",
        default=None,
        help="comma-separated views, anchor first (default: the config's; policies/tcn.toml: "
        "third_person,first_person,robot_first_person). "
        "Add robot_first_person for the robot's tool camera along method 1's execution of each training take",
    )
    parser.add_argument(
        "--robot-views-cache",
        type=Path,
        default=None,
        metavar="DIR",
        help="keep the robot_first_person frames here (one safetensors file per episode) and reuse them",
    )
    parser.add_argument(
        "--robot-views-episodes",
        default=None,
        metavar="K,...",
        help="give robot_first_person views only to these training episodes (default: every training take)",
    )
    runtime.add_threads_argument(parser)


def _config(args: argparse.Namespace) -> TcnConfig:
    over: dict[str, Any] = {"steps": args.steps, "seed": args.seed}
    if getattr(args, "views", None):
        over["views"] = [v.strip() for v in args.views.split(",") if v.strip()]
    cfg = runtime.load_recipe(TcnConfig, args.config, over, default=DEFAULT_CONFIG)
    if args.backbone_weights is None:
        return cfg
    return runtime.load_recipe(
        TcnConfig, None, {**to_dict(cfg), "backbone": "inception", "image_size": max(cfg.image_size, 75)}
    )


def run(args: argparse.Namespace) -> int:
    runtime.set_threads(args.threads)
    cfg = _config(args)
    takes = load_takes(args.dataset, cfg.image_size, cfg.frame_stride, args.task)
    train, val = split_by_demonstrator(takes, cfg.val_fraction, cfg.seed)
    if "robot_first_person" in cfg.views:  # method 1's robot runs of the training takes only
        episodes = [t.episode for t in train]
        if args.robot_views_episodes:
            wanted = {int(k) for k in args.robot_views_episodes.split(",")}
            episodes = [k for k in episodes if k in wanted]
            if not episodes:
                raise ConfigError(
                    f"--robot-views-episodes {args.robot_views_episodes}: none is a training take"
                )
        robot = robot_views(args.dataset, episodes, cfg.image_size, args.robot_views_cache)
        offsets = None  # spatial negatives: the same runs with method 1's path moved (robot_views.offsets_m)
        if cfg.spatial_negatives > 0:
            offsets = robot_views(
                args.dataset, episodes, cfg.image_size, args.robot_views_cache, offsets=cfg.spatial_offsets_m
            )
        train = with_robot_views(train, robot, cfg.frame_stride, offsets)
    config = {"tcn": to_dict(cfg), "dataset": str(args.dataset), "task": args.task, "out": str(args.out)}
    with runtime.train_log(
        "tcn", config, cfg.seed, recipe=runtime.recipe_file(args.config, DEFAULT_CONFIG)
    ) as log:

        def on_step(step: int, loss: float, active: float) -> None:
            log.set_time(frame=step)
            log.scalars("train/loss", loss)
            log.scalars("train/active", active)

        t0 = time.perf_counter()
        model, losses = train_tcn(train, cfg, args.backbone_weights, on_step)
        seconds = time.perf_counter() - t0
        acc, chance = takes_alignment(model, val, cfg.align_k)
        train_acc, _ = takes_alignment(model, train[: len(val) or 1], cfg.align_k)
        extra = {
            "task": args.task, "train_demonstrators": sorted({t.demonstrator for t in train}),
            "val_demonstrators": sorted({t.demonstrator for t in val}), "alignment_val": acc,
            "alignment_train": train_acc, "alignment_chance": chance, "align_k": cfg.align_k,
            "final_loss": float(np.mean(losses[-50:])), "train_seconds": seconds,
        }  # fmt: skip
        out = runtime.finish(log, TcnEmbedder(model, extra), args.out, "TCN checkpoint (model.safetensors + config.json)",
                             **{k: v for k, v in extra.items() if not isinstance(v, list)})  # fmt: skip
    text = (f"{len(train)} train / {len(val)} held-out takes, {cfg.steps} steps in {seconds:.0f} s, "
            f"loss {extra['final_loss']:.4f}; alignment ±{cfg.align_k} frames: held-out {acc:.1%} "
            f"(train {train_acc:.1%}, chance {chance:.1%})")  # fmt: skip
    print(runtime.summary_line("tcn", text, out, log))
    return 0
