"""The TCN spatial-resolution study (docs/mop_rl.md, "Which TCN sees where the mop is").

.venv/bin/python scripts/tcn_study.py robot-views --dataset D --cache RV --episodes 0,...,7 [--sizes 32,48,64]
    method 1's robot first-person views of training takes (MIL track -> IK -> UR10e), tracked once
    and rendered at every size, in the cache format `mimic train tcn --robot-views-cache` reads;
    plus the same run with the track offset by 15 cm (--offset-m) along +-u and +-v
    (RV/offsets_*.safetensors; --offsets-only: only those). --path truth runs the simulated footage's
    true mop path instead of the track: an oracle diagnostic of what a perfect tracker would teach.
.venv/bin/python scripts/tcn_study.py render --dataset D --out C [--sizes 32,48,64] [--episodes K,...]
    the imitation and the 26 declared perturbations of every take, run once through PILQR's simulator
    with the robot's first-person frames at every size (mimic.eval.tcn_study), one file per take.
.venv/bin/python scripts/tcn_study.py train --dataset D --out T --people 0[,1] [--config tcn.toml]
        [--views third_person,first_person,robot_first_person] [--robot-views-cache RV]
        [--robot-episodes K,...] [--set key=value ...]
    a TCN trained on those demonstrators' takes only (the others are never read).
.venv/bin/python scripts/tcn_study.py eval --cache C --tcn T --episodes K,... [--config policies/pilqr.toml]
        [--select-on K,...] [--out J]
    per take: Kendall's tau of the TCN term vs the distance to the human's path, the per-axis curve,
    the lowest-cost candidate under the recipe's weights and under the TCN term alone; with
    --select-on the weight rule of `mimic train pilqr --select-weights` applied to those takes and
    the held-out count under the chosen weights.
.venv/bin/python scripts/tcn_study.py probe --dataset D --size 48 --test-people 2,3,4 [--train-people 0,1]
        [--camera third_person|first_person] [--steps 4000] [--seed 0] [--colour-jitter 0.3] --out J
    a supervised bound (mimic.eval.mop_probe): the TCN's network trained with the true mop position
    of simulated footage as its target, on the training people's frames, scored on the test people's:
    per take the per-frame error and the bias (mean error), in cm.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from mimic.robots.render_env import setup_rendering

OFFSET_M = 0.15


def _ints(s: str | None) -> list[int]:
    return [int(k) for k in s.split(",")] if s else []


def _execute_sizes(
    q_traj: np.ndarray, sizes: list[int], camera: str = "first_person"
) -> dict[int, np.ndarray]:
    """mimic.policies.mop_tracking.pipeline.execute's video of ``camera``, rendered at every size."""
    from mimic.robots.ur10e_mop import UR10eMopAdapter
    from mimic.robots.ur10e_start import LEAD_IN_S, lead_in

    r = UR10eMopAdapter()
    try:
        lead_in(r, q_traj[0], LEAD_IN_S)
        frames: dict[int, list[np.ndarray]] = {s: [] for s in sizes}
        for t, q in enumerate(q_traj):
            if t > 0:
                r.apply_joint_targets(q)
            for s in sizes:
                frames[s].append(r.render(camera, s, s))
        return {s: np.array(f) for s, f in frames.items()}
    finally:
        r.close()


def _offsets_file(k: int, m: float) -> str:
    """The offset runs of one size (m) of take ``k``; the 15 cm runs keep their first name."""
    return (
        f"offsets_{k:06d}_48px.safetensors"
        if m == OFFSET_M
        else f"offsets_{k:06d}_48px_{m * 100:g}cm.safetensors"
    )


def robot_views(a: argparse.Namespace) -> None:
    from safetensors.numpy import save_file

    from mimic.policies.mop_tracking.ik import solve_waypoints
    from mimic.policies.mop_tracking.pipeline import track_human, waypoints_world
    from mimic.policies.pilqr.perturb import clip_to_box
    from mimic.robots.ur10e_scene import HOME_Q_RAD

    sizes = _ints(a.sizes)
    for k in _ints(a.episodes):
        t0 = time.time()
        track = track_human(a.dataset, k)
        # --path truth, the oracle diagnostic: the simulated footage's true mop path, not the MIL track
        if a.path == "truth":
            if not np.isfinite(track.truth_uv_m).all():
                raise SystemExit(
                    f"{a.dataset} episode {k}: no ground truth (real footage?); --path truth needs it"
                )
            track = dataclasses.replace(track, uv_m=track.truth_uv_m)
        frames = {}
        if not a.offsets_only:
            frames = _execute_sizes(
                solve_waypoints(waypoints_world(track.uv_m), HOME_Q_RAD).q_rad, sizes, a.camera
            )
        for s, f in frames.items():
            path = a.cache / f"episode_{k:06d}_{s}px.safetensors"
            a.cache.mkdir(parents=True, exist_ok=True)
            save_file(
                {"frames": f},
                str(path.with_suffix(".tmp")),
                metadata={"dataset": str(a.dataset.resolve()), "episode": str(k), "size": str(s)},
            )
            path.with_suffix(".tmp").replace(path)
        m = a.offset_m
        offs = {}
        for name, d in (("u+", (m, 0)), ("u-", (-m, 0)), ("v+", (0, m)), ("v-", (0, -m))):
            uv = clip_to_box(track.uv_m + np.array(d))
            offs[name] = _execute_sizes(
                solve_waypoints(waypoints_world(uv), HOME_Q_RAD).q_rad, [48], a.camera
            )[48]
        a.cache.mkdir(parents=True, exist_ok=True)
        save_file(offs, str(a.cache / _offsets_file(k, m)))
        print(
            json.dumps({"episode": k, "seconds": round(time.time() - t0, 1), "frames": len(track.uv_m)}),
            flush=True,
        )


def render(a: argparse.Namespace) -> None:
    from mimic.config import load_toml
    from mimic.data.io import load_dataset
    from mimic.eval.tcn_study import render_take, save_take
    from mimic.policies.pilqr.config import PilqrConfig

    cfg = load_toml(PilqrConfig, a.config)
    sizes = tuple(_ints(a.sizes))
    n = int(load_dataset(a.dataset).meta.total_episodes)
    for k in _ints(a.episodes) or list(range(n)):
        if (a.out / f"episode_{k:06d}.safetensors").is_file():
            continue  # rendered already (the file is written whole or not at all)
        t0 = time.time()
        arrays = render_take(a.dataset, k, cfg.horizon, cfg.control_hz, sizes, a.camera)
        meta = {
            "dataset": str(a.dataset.resolve()),
            "episode": k,
            "sizes": list(sizes),
            "horizon": cfg.horizon,
            "control_hz": cfg.control_hz,
            "camera": a.camera,
        }
        save_take(a.out / f"episode_{k:06d}.safetensors", arrays, meta)
        print(json.dumps({"episode": k, "seconds": round(time.time() - t0, 1)}), flush=True)


def _cached_takes(root: Path, size: int, stride: int, cache: Path | None) -> list:
    """load_takes, kept as one safetensors file per size and stride (decoding the videos is most of a
    short training's time)."""
    from safetensors import safe_open
    from safetensors.numpy import load_file, save_file

    from mimic.policies.tcn.data import Take, load_takes

    path = cache / f"takes_{size}px_stride{stride}.safetensors" if cache else None
    if path is not None and path.is_file():
        arrays = load_file(str(path))
        with safe_open(str(path), "np") as f:
            meta = json.loads(f.metadata()["takes"])
        return [
            Take(
                arrays[f"{i}/third"],
                arrays[f"{i}/first"],
                m["fps"],
                m["demonstrator"],
                m["task"],
                m["episode"],
            )
            for i, m in enumerate(meta)
        ]
    takes = load_takes(root, size, stride)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {f"{i}/{v}": getattr(t, v) for i, t in enumerate(takes) for v in ("third", "first")}
        meta = [
            {"fps": t.fps, "demonstrator": t.demonstrator, "task": t.task, "episode": t.episode}
            for t in takes
        ]
        save_file(arrays, str(path), metadata={"takes": json.dumps(meta), "dataset": str(root.resolve())})
    return takes


def train(a: argparse.Namespace) -> None:
    from mimic.config import to_dict
    from mimic.policies import runtime
    from mimic.policies.tcn.config import TcnConfig
    from mimic.policies.tcn.embed import save_tcn
    from mimic.policies.tcn.robot_views import robot_views as cached_views
    from mimic.policies.tcn.robot_views import with_robot_views
    from mimic.policies.tcn.train import DEFAULT_CONFIG, train_tcn

    over: dict = {}
    for kv in a.set or []:
        key, val = kv.split("=", 1)
        over[key] = json.loads(val)
    if a.views:
        over["views"] = a.views.split(",")
    cfg = runtime.load_recipe(TcnConfig, a.config, over, default=DEFAULT_CONFIG)
    people = a.people.split(",")
    takes = _cached_takes(a.dataset, cfg.image_size, cfg.frame_stride, a.takes_cache)
    others = sorted({t.demonstrator for t in takes} - set(people))
    takes = [t for t in takes if t.demonstrator in people]
    if "robot_first_person" in cfg.views:
        eps = [t.episode for t in takes if not a.robot_episodes or t.episode in _ints(a.robot_episodes)]
        offsets = None
        if cfg.spatial_negatives > 0:  # the offset runs `robot-views` wrote (order of robot_views.OFFSETS_M)
            from safetensors.numpy import load_file

            offsets = {}
            for k in eps:  # per size in cfg.spatial_offsets_m, in robot_views.offsets_m's order
                files = [
                    load_file(str(a.robot_views_cache / _offsets_file(k, m))) for m in cfg.spatial_offsets_m
                ]
                offsets[k] = np.stack([f[n] for f in files for n in ("u+", "u-", "v+", "v-")])
        takes = with_robot_views(
            takes,
            cached_views(a.dataset, eps, cfg.image_size, a.robot_views_cache),
            cfg.frame_stride,
            offsets,
        )
    t0 = time.time()
    model, losses = train_tcn(takes, cfg, progress=False)
    extra = {
        "train_demonstrators": people,
        "val_demonstrators": others,
        "train_seconds": time.time() - t0,
        "final_loss": float(np.mean(losses[-50:])),
        "study_config": to_dict(cfg),
        "robot_view_episodes": [t.episode for t in takes if t.robot_first is not None],
    }
    save_tcn(a.out, model, extra)
    print(
        json.dumps({"out": str(a.out), **{k: v for k, v in extra.items() if k != "study_config"}}), flush=True
    )


def _summary(rows: list[dict]) -> dict:
    taus = np.array([r["kendall_tau"] for r in rows])
    return {
        "takes": len(rows),
        "tau_mean": float(taus.mean()),
        "tau_per_take": [round(float(t), 3) for t in taus],
        "imitation_lowest": int(sum(r["imitation_lowest"] for r in rows)),
        "imitation_lowest_tcn_only": int(sum(r["tcn_only_lowest"] == "imitation" for r in rows)),
        # the ceiling: takes on which the imitation is the candidate nearest the human's path
        "imitation_closest": int(sum(r["closest_to_path"] == "imitation" for r in rows)),
        "auc_mean": float(np.mean([r["auc"] for r in rows])),
    }


def _rows(tcn, loaded: dict, episodes: list[int], cfg, tcn_only) -> list[dict]:
    from mimic.eval.tcn_study import evaluate_take

    rows = []
    for k in episodes:
        r = evaluate_take(tcn, loaded[k], cfg, f"episode {k}")
        lo = evaluate_take(tcn, loaded[k], tcn_only, f"episode {k}")["lowest"]
        rows.append(
            {
                "episode": k,
                "kendall_tau": r["kendall_tau"],
                "lowest": r["lowest"],
                "imitation_lowest": r["imitation_lowest"],
                "auc": r["auc"],
                "tcn_only_lowest": lo,
                "closest_to_path": r["closest_to_path"],
                "curve": r["curve"],
                "measures": r["measures"],
                "costs": r["costs"],
            }
        )
    return rows


def evaluate(a: argparse.Namespace) -> None:
    from mimic.config import load_toml
    from mimic.eval.tcn_study import evaluate_take, load_take
    from mimic.policies.pilqr import weights as sel
    from mimic.policies.pilqr.config import PilqrConfig
    from mimic.policies.tcn.embed import load_tcn

    cfg = load_toml(PilqrConfig, a.config)
    tcn_only = sel.with_weights(cfg, {"alpha": 1.0, "beta": 0.0, "a1": 0.0, "a2": 0.0, "action_weight": 0.0})
    eps = sorted({k for e in a.episodes for k in _ints(e)} | set(_ints(a.select_on)))
    loaded = {k: load_take(a.cache / f"episode_{k:06d}.safetensors")[0] for k in eps}
    for i, (tcn_dir, episodes, out) in enumerate(zip(a.tcn, a.episodes, a.out, strict=True)):
        tcn = load_tcn(tcn_dir)
        doc: dict = {"tcn": str(tcn_dir), "config": str(a.config)}
        rows = _rows(tcn, loaded, _ints(episodes), cfg, tcn_only)
        doc |= {"summary": _summary(rows), "takes": rows}
        if a.select_on and i == len(a.tcn) - 1:  # the weight rule for the last --tcn only
            takes = {}
            for k in _ints(a.select_on):
                r = evaluate_take(tcn, loaded[k], cfg, f"episode {k}")
                takes[k] = (r["v"], {n: (X, U) for n, (X, U, _) in r["runs"].items()})
            best = sel.select(cfg, takes)
            rows_sel = _rows(tcn, loaded, _ints(episodes), sel.with_weights(cfg, best["weights"]), tcn_only)
            doc["selected"] = {
                "weights": best["weights"],
                "criterion": best["criterion"],
                "auc_per_take": {str(k): v for k, v in best["auc_per_take"].items()},
                "summary": _summary(rows_sel),
                "lowest": [r["lowest"] for r in rows_sel],
                "takes": rows_sel,
            }
        print(
            json.dumps(
                {
                    "tcn": str(tcn_dir),
                    **doc["summary"],
                    "lowest": [r["lowest"] for r in rows],
                    **(
                        {"selected": {k: v for k, v in doc["selected"].items() if k != "takes"}}
                        if "selected" in doc
                        else {}
                    ),
                }
            ),
            flush=True,
        )
        Path(out).write_text(json.dumps(doc, indent=1))


def probe(a: argparse.Namespace) -> None:
    from mimic.eval.mop_probe import LabelledFrames, run_probe
    from mimic.policies.mop_tracking.pipeline import load_episode
    from mimic.policies.tcn.data import load_takes

    test_people = {str(p) for p in _ints(a.test_people)}
    train_people = {str(p) for p in _ints(a.train_people)} if a.train_people else None
    train, test = {}, {}
    for t in load_takes(a.dataset, a.size):
        person = str(t.demonstrator)
        if person not in test_people and train_people is not None and person not in train_people:
            continue
        _, env, _, _ = load_episode(a.dataset, t.episode)
        frames = t.third if a.camera == "third_person" else t.first
        n = min(len(frames), len(env))
        ok = np.isfinite(env[:n, :2]).all(axis=1)
        if not ok.any():
            raise SystemExit(
                f"{a.dataset} episode {t.episode}: no ground truth (real footage?); the probe needs it"
            )
        (test if person in test_people else train)[f"episode {t.episode}"] = LabelledFrames(
            frames[:n][ok], env[:n, :2][ok], person
        )
    if not test:
        raise SystemExit(f"{a.dataset}: no takes of --test-people {a.test_people}")
    t0 = time.time()
    out = run_probe(
        train, test, a.size, steps=a.steps, seed=a.seed, colour_jitter=a.colour_jitter, progress=True
    )
    out |= {"dataset": str(a.dataset), "camera": a.camera, "steps": a.steps, "seed": a.seed, "colour_jitter": a.colour_jitter,
            "train_people": sorted({t.person for t in train.values()}), "test_people": sorted(test_people)}  # fmt: skip
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(out, indent=1))
    s_tr, s_te = out["train"]["summary"], out["test"]["summary"]
    print(
        f"probe {a.size} px, {a.camera}, {len(train)} training takes ({len(out['train_people'])} people): "
        f"take bias RMS u/v {s_te['bias_rms_cm'][0]:.1f}/{s_te['bias_rms_cm'][1]:.1f} cm on the test people "
        f"({s_tr['bias_rms_cm'][0]:.1f}/{s_tr['bias_rms_cm'][1]:.1f} on the training people), "
        f"{time.time() - t0:.0f} s -> {a.out}"
    )


def main() -> None:
    setup_rendering()
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="what", required=True)
    rv = sub.add_parser("robot-views")
    rv.add_argument("--dataset", type=Path, required=True)
    rv.add_argument("--cache", type=Path, required=True)
    rv.add_argument("--episodes", required=True)
    rv.add_argument("--sizes", default="32,48,64")
    rv.add_argument("--offset-m", type=float, default=OFFSET_M, help="size of the four offset runs (m)")
    rv.add_argument(
        "--offsets-only", action="store_true", help="only the offset runs (method 1's are cached)"
    )
    rv.add_argument("--camera", default="first_person", help="the robot camera the views are rendered from")
    rv.add_argument(
        "--path", choices=("track", "truth"), default="track",
        help="the path the robot runs: method 1's MIL track, or (a diagnostic, simulated footage only) the true one",
    )  # fmt: skip
    rp = sub.add_parser("render")
    rp.add_argument("--dataset", type=Path, required=True)
    rp.add_argument("--out", type=Path, required=True)
    rp.add_argument("--sizes", default="32,48,64")
    rp.add_argument("--episodes", default=None)
    rp.add_argument("--config", type=Path, default=Path("policies/pilqr.toml"))
    rp.add_argument(
        "--camera", default="first_person", help="the robot camera the candidates' frames are from"
    )
    tp = sub.add_parser("train")
    tp.add_argument("--dataset", type=Path, required=True)
    tp.add_argument("--out", type=Path, required=True)
    tp.add_argument("--people", required=True)
    tp.add_argument("--config", type=Path, default=None)
    tp.add_argument("--views", default=None)
    tp.add_argument("--robot-views-cache", type=Path, default=None)
    tp.add_argument("--robot-episodes", default=None)
    tp.add_argument("--set", action="append")
    tp.add_argument("--takes-cache", type=Path, default=None)
    ep = sub.add_parser("eval")
    ep.add_argument("--cache", type=Path, required=True)
    ep.add_argument("--tcn", type=Path, action="append", required=True)
    ep.add_argument("--episodes", action="append", required=True, help="one list per --tcn")
    # --select-on: the weight rule of `mimic train pilqr --select-weights` on these (training) takes,
    # for the last --tcn
    ep.add_argument("--config", type=Path, default=Path("policies/pilqr.toml"))
    ep.add_argument("--select-on", default=None)
    ep.add_argument("--out", type=Path, action="append", required=True, help="one JSON file per --tcn")
    pp = sub.add_parser(
        "probe",
        description="A supervised bound: the TCN's network trained with the true mop position of simulated "
        "footage, scored on people it never saw (per take: per-frame error and bias, in cm).",
    )
    pp.add_argument("--dataset", type=Path, required=True, help="a mop-video dataset of simulated footage")
    pp.add_argument("--size", type=int, default=48, help="image size in pixels (the TCN recipe's: 48)")
    pp.add_argument("--test-people", required=True, help="demonstrator ids scored, never trained on")
    pp.add_argument("--train-people", default=None, help="demonstrator ids trained on (default: all others)")
    pp.add_argument(
        "--camera",
        choices=("third_person", "first_person"),
        default="third_person",
        help="the human's camera",
    )
    pp.add_argument("--steps", type=int, default=4000, help="optimiser steps of 32 frames")
    pp.add_argument("--seed", type=int, default=0, help="initialisation and sampling seed")
    pp.add_argument(
        "--colour-jitter", type=float, default=0.0, help="per-channel gain range of training frames"
    )
    pp.add_argument("--out", type=Path, required=True, help="JSON file of per-take errors and summaries")
    a = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    commands = {
        "robot-views": robot_views,
        "render": render,
        "train": train,
        "eval": evaluate,
        "probe": probe,
    }
    commands[a.what](a)


if __name__ == "__main__":
    main()
