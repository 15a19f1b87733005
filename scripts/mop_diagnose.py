"""Diagnostics behind docs/mop.md and docs/mop_rl.md (Table VII's shortfalls, measured).

.venv/bin/python scripts/mop_diagnose.py reach [--near-x 0.70,0.90]
    IK coverage of the yellow box (19 x 25 grid) for the fixed 40° handle, per stand position.
.venv/bin/python scripts/mop_diagnose.py perfect-tracker CKPT...
    method 1 with the human's *true* mop path instead of the MIL track (same IK, robot and
    Table VII scoring), for mop-tracking checkpoints; plus how well the box flow and the
    tracked velocity follow the true mop velocity, and the robot's lag behind its waypoints.
.venv/bin/python scripts/mop_diagnose.py reward PILQR_CKPT...
    the eq. 4.2 TCN term of the trained controller, of the home posture held, and of the IK of
    the human's true path (an imitation), on PILQR's own simulator and cost; for a run started
    with --init-tracking also of its starting controller (method 1's targets, open loop).
.venv/bin/python scripts/mop_diagnose.py specificity --dataset D --tcn T [--episodes K,...] [--out F.json]
    reward specificity (mimic.eval.mop_reward): per held-out take the TCN cost of an imitation of
    the human's true path vs 20 controllers displaced by 0.05-0.4 m; ROC AUC per take, its mean
    over takes with a bootstrap interval, and the relative cost by displacement.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

from mimic.robots.render_env import setup_rendering


def reach(near_x: list[float]) -> None:
    import mimic.policies.mop_tracking.ik as ik
    from mimic.robots.ur10e_scene import BOX_DEPTH_M, BOX_WIDTH_M, HOME_Q_RAD

    us = np.linspace(0.02, BOX_DEPTH_M - 0.02, 19)
    vs = np.linspace(-BOX_WIDTH_M / 2 + 0.02, BOX_WIDTH_M / 2 - 0.02, 25)
    for x0 in near_x:  # IK is in the world frame: a stand further back = the box further forward
        ok = np.array(
            [ik.solve_waypoints(np.stack([np.full(len(vs), x0 + u), vs], 1), HOME_Q_RAD).success for u in us]
        )
        print(f"near edge at {x0:.2f} m: {ok.mean():.1%} of the box reachable")
        for i in range(len(us))[::-1]:
            print(f"  u={us[i]:.2f} " + "".join("#" if o else "." for o in ok[i]))


def _velocity_cosine(flow: np.ndarray, uv: np.ndarray, px_per_m: float = 100.0) -> float:
    """Cosine of mean box flow (ortho px, v up = −row) with a path's velocity (box m)."""
    from mimic.vision.flow import cosine_similarity

    v = np.diff(uv, axis=0) * px_per_m
    return cosine_similarity(flow, np.stack([v[:, 0], -v[:, 1]], 1))[0]


def perfect_tracker(ckpts: list[Path]) -> None:
    from mimic.eval.mop_metrics import score
    from mimic.policies.checkpoint import load_checkpoint
    from mimic.policies.mop_tracking.ik import solve_waypoints
    from mimic.policies.mop_tracking.pipeline import (
        execute,
        load_episode,
        robot_box_warp,
        waypoints_world,
        world_to_uv,
    )
    from mimic.robots.ur10e_scene import HOME_Q_RAD
    from mimic.vision.flow import mean_flow
    from mimic.vision.warp import make_warp

    rw = robot_box_warp(128)
    for ck in ckpts:
        doc, t = load_checkpoint(ck, "mop-tracking")
        frames, env, task, _ = load_episode(Path(doc["config"]["dataset"]), int(doc["config"]["episode"]))
        hw = make_warp(t["corners_px"], t["corner_uv_m"], doc["config"].get("px_per_m", 100.0))
        human_ortho = [hw.warp(f) for f in frames]
        truth = env[:, :2]
        run = execute(solve_waypoints(waypoints_world(truth), HOME_Q_RAD).q_rad, size=128)
        robot_uv = world_to_uv(run.mop_head_world_m[:, :2])
        s = score(human_ortho, [rw.warp(f) for f in run.frames], t["uv_m"], robot_uv, truth)
        lag = [np.linalg.norm(robot_uv[k:] - truth[: len(truth) - k], axis=1).mean() for k in range(13)]
        tracked_flow = np.diff(t["uv_m"], axis=0) * 100.0 * np.array([1.0, -1.0])
        print(json.dumps({
            "checkpoint": str(ck), "task": task, "perfect_tracker_cosine": round(s.cosine, 4),
            "perfect_tracker_distance_to_true_m": round(s.distance_truth_m, 4),
            "robot_lag_frames": int(np.argmin(lag)),
            "human_box_flow_vs_true_mop_velocity": round(_velocity_cosine(mean_flow(human_ortho), truth), 4),
            "tracked_velocity_vs_true_velocity": round(_velocity_cosine(tracked_flow, truth), 4),
        }))  # fmt: skip


def reward(ckpts: list[Path]) -> None:
    from mimic.policies.mop_tracking.ik import solve_waypoints
    from mimic.policies.mop_tracking.pipeline import load_episode, waypoints_world
    from mimic.policies.pilqr.lqr import LinearGaussianController
    from mimic.policies.pilqr.rollout import load_controller, rollout
    from mimic.robots.ur10e_scene import HOME_Q_RAD

    for ck in ckpts:
        pol = load_controller(ck)
        _, env, task, _ = load_episode(Path(pol.meta["dataset"]), pol.human_episode)
        idx = pol.human_frame_index
        q_true = solve_waypoints(waypoints_world(env[:, :2]), HOME_Q_RAD).q_rad[idx]
        T = len(idx)

        K0 = np.zeros(pol.controller.K.shape)

        def open_loop(k: np.ndarray, pol=pol, K0=K0) -> object:
            return dataclasses.replace(pol, controller=LinearGaussianController(K0, k, pol.controller.Sigma))

        row = {"checkpoint": str(ck), "task": task}
        cases = [
            ("pilqr", pol),
            ("home", open_loop(np.tile(HOME_Q_RAD, (T, 1)))),
            ("imitation", open_loop(q_true)),
        ]
        init = pol.meta.get("init", "home")
        if init != "home":  # trained with --init-tracking: also its starting controller
            from mimic.policies.mop_tracking.policy import TrackingPolicy

            cases.append(("start", open_loop(TrackingPolicy.from_pretrained(init).q_rad[idx])))
        for name, p in cases:
            out = rollout(p, cameras=())
            uv = out["mop_box_uvz_m"][1:, :2]
            row[name] = {
                "tcn_term": round(float(out["cost_terms"]["tcn"].sum()), 1),
                "height_term": round(float(out["cost_terms"]["height"].sum()), 1),
                "distance_to_true_m": round(float(np.linalg.norm(uv - env[idx, :2], axis=1).mean()), 3),
            }
        print(json.dumps(row))


def specificity(dataset: Path, tcn: Path, episodes: str | None, n: int, out: Path | None) -> None:
    from mimic.config import load_toml
    from mimic.data.spec import read_episode_meta
    from mimic.eval.mop_reward import summarize, take_specificity
    from mimic.policies.checkpoint import read_config
    from mimic.policies.pilqr.config import PilqrConfig
    from mimic.policies.pilqr.mop import MopSim

    pilqr_toml = Path("policies/pilqr.toml")
    cfg = load_toml(PilqrConfig, pilqr_toml) if pilqr_toml.is_file() else PilqrConfig()
    held_out = {str(d) for d in read_config(tcn).get("extra", {}).get("val_demonstrators", [])}
    metas = read_episode_meta(dataset)
    eps = (
        [int(k) for k in episodes.split(",")]
        if episodes
        else [i for i, m in enumerate(metas) if str(m.get("demonstrator")) in held_out]
    )
    sim = MopSim(tcn, cfg.control_hz, cfg.image_size)
    rows = []
    for k in eps:
        r = take_specificity(dataset, k, sim, cfg, n=n)
        rows.append(r)
        print(json.dumps({
            "episode": k, "task": r.task, "demonstrator": r.demonstrator, "auc": round(r.auc, 3),
            "imitation_tcn_cost": round(r.imitation_cost, 2), "imitation_distance_m": round(r.imitation_distance_m, 3),
            "displaced_tcn_cost_min_median_max": [round(float(f(r.displaced_cost)), 2) for f in (np.min, np.median, np.max)],
        }), flush=True)  # fmt: skip
    sim.close()
    summary = {"tcn": str(tcn), "dataset": str(dataset), "displaced_per_take": n, **summarize(rows)}
    print(json.dumps(summary))
    if out is not None:
        out.write_text(json.dumps({**summary, "per_take": [
            {"episode": r.episode, "task": r.task, "demonstrator": r.demonstrator, "auc": r.auc,
             "imitation_cost": r.imitation_cost, "imitation_distance_m": r.imitation_distance_m,
             "displaced_cost": r.displaced_cost.tolist(), "displacement_m": r.displacement_m.tolist()}
            for r in rows]}, indent=1))  # fmt: skip


def perturb(dataset: Path, tcn: Path, config: Path, episodes: str | None, out: Path | None) -> None:
    """Per take: every declared perturbation's cost under a recipe's weights and its distance to the
    human's true path; whether the imitation is the lowest-cost candidate (default: held-out takes)."""
    from mimic.config import load_toml
    from mimic.data.io import read_info
    from mimic.eval.mop_resolution import take_resolution
    from mimic.policies.pilqr import weights as sel
    from mimic.policies.pilqr.config import PilqrConfig
    from mimic.policies.pilqr.mop import MopSim, human_embeddings
    from mimic.policies.pilqr.perturb import candidate_runs, human_uv_at_steps
    from mimic.policies.tcn.policy import TcnEmbedder
    from mimic.robots.ur10e_scene import BOX_NEAR_X_M

    cfg = load_toml(PilqrConfig, config)
    emb = TcnEmbedder.from_pretrained(tcn)
    held = [str(p) for p in emb.extra.get("val_demonstrators", [])]
    train = set(sel.training_episodes(dataset, held))
    n_eps = int(read_info(dataset)["total_episodes"])
    eps = [int(k) for k in episodes.split(",")] if episodes else [k for k in range(n_eps) if k not in train]
    sim, rows = MopSim(str(tcn.resolve()), cfg.control_hz, cfg.image_size), []
    for k in eps:
        human = human_embeddings(dataset, k, emb.model, cfg.horizon, cfg.control_hz)
        uv_frames, ok = sel.take_path(dataset, k)
        uv = human_uv_at_steps(uv_frames, ok, human.frame_index, f"{dataset} episode {k}")
        runs = candidate_runs(sim, uv, cfg.horizon)
        costs = sel.total_costs(cfg, human.v, {n: (X, U) for n, (X, U, _) in runs.items()})
        dist = {n: float(np.linalg.norm(h[:, :2] - np.stack([uv[:-1, 0] + BOX_NEAR_X_M, uv[:-1, 1]], 1), axis=1).mean())
                for n, (_, _, h) in runs.items()}  # fmt: skip
        low = min(costs, key=lambda n: costs[n])
        res = take_resolution(runs, human.v, uv)
        rows.append({"episode": k, "task": human.task, "lowest": low, "imitation_lowest": low == "imitation",
                     "auc": sel.imitation_auc(costs), "costs": costs, "distance_m": dist,
                     "kendall_tau": res["kendall_tau"], "curve": res["curve"], "measures": res["measures"],
                     "closest_to_path": res["closest_to_path"]})  # fmt: skip
        print(json.dumps({kk: v for kk, v in rows[-1].items() if kk not in ("costs", "distance_m", "measures", "curve")}
                         | {"lowest_distance_m": round(dist[low], 4)}), flush=True)  # fmt: skip
    sim.close()
    share = float(np.mean([r["imitation_lowest"] for r in rows])) if rows else float("nan")
    ceiling = float(np.mean([r["closest_to_path"] == "imitation" for r in rows])) if rows else float("nan")
    print(json.dumps({"takes": len(rows), "imitation_lowest_share": share, "imitation_closest_share": ceiling,
                      "mean_auc": float(np.mean([r["auc"] for r in rows])) if rows else float("nan")}))  # fmt: skip
    if out is not None:
        out.write_text(json.dumps(rows, indent=1))


def table7(reports: list[Path]) -> None:
    from mimic.eval.mop_metrics import mean_interval

    docs = [json.loads((r / "results.json").read_text()) for r in reports]
    for d, r in zip(docs, reports, strict=True):
        print(json.dumps({"report": str(r), "episode": d["episode"], "task": d["task"], **{
            m: {k: round(v, 4) for k, v in s.items() if k in ("cosine", "distance_m", "distance_truth_m")}
            for m, s in d["methods"].items()}}))  # fmt: skip
    for m in ("tracking", "tcn-pilqr", "tracking-window"):
        rows = [d["methods"][m] for d in docs if m in d["methods"]]
        if rows:
            summary = {k: [round(x, 4) for x in mean_interval([r[k] for r in rows])]
                       for k in ("cosine", "distance_m", "distance_truth_m")}  # fmt: skip
            print(json.dumps({"method": m, "takes": len(rows), **summary}))
    pairs = [(d["methods"]["tcn-pilqr"]["distance_m"], d["methods"]["tracking-window"]["distance_m"])
             for d in docs if "tcn-pilqr" in d["methods"] and "tracking-window" in d["methods"]]  # fmt: skip
    if pairs:  # paired: method 2's distance minus method 1's on the same frames (< 0: method 2 closer)
        diff = [a - b for a, b in pairs]
        print(json.dumps({"paired": "tcn-pilqr - tracking-window distance_m", "takes": len(diff),
                          "mean_interval": [round(x, 4) for x in mean_interval(diff)]}))  # fmt: skip


def sync(raw: Path, search_s: float = 8.0) -> None:
    from mimic.vision import sync as sy
    from mimic.vision.video import read_frames, video_info

    err: dict[str, list[int]] = {"symmetry": [], "extremum": []}
    off: dict[str, list[int]] = {"symmetry": [], "extremum": []}
    for take in sorted(p for p in raw.iterdir() if (p / "truth.json").exists()):
        truth = json.loads((take / "truth.json").read_text())["cameras"]
        got = {}
        for cam in ("third_person", "first_person"):
            fps = video_info(take / f"{cam}.mp4")[0]
            cs, _ = sy.track_sheet(read_frames(take / f"{cam}.mp4", stop=int(search_s * fps)))
            new, axis = sy.clapper_frame(cs)
            a, b = sy.first_visible_run(np.all(np.isfinite(cs), axis=1))
            s = cs[a:b, axis]
            ok = np.isfinite(s)
            old = a + int(np.argmax(np.where(ok, np.abs(s - s[ok][0]), -np.inf)))
            g = truth[cam]["clapper_frame"]
            got[cam] = {"symmetry": new - g, "extremum": old - g}
        for k in err:
            err[k] += [got[c][k] for c in got]
            off[k].append(got["first_person"][k] - got["third_person"][k])
    for what, d in (("clapper frames", err), ("view offsets", off)):
        for k, v in d.items():
            a = np.abs(v)
            print(
                f"{what}, {k}: exact {(a == 0).sum()}, off by 1 {(a == 1).sum()}, more {(a > 1).sum()} of {len(a)}"
            )


def main() -> None:
    setup_rendering()
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="what", required=True)
    sub.add_parser("reach").add_argument("--near-x", default="0.70,0.80,0.85,0.90,1.00")
    sub.add_parser("perfect-tracker").add_argument("ckpts", nargs="+", type=Path)
    sub.add_parser("reward").add_argument("ckpts", nargs="+", type=Path)
    sub.add_parser("sync").add_argument("raw", type=Path)
    sub.add_parser("table7").add_argument("reports", nargs="+", type=Path)
    pp = sub.add_parser("perturb")
    pp.add_argument("--dataset", type=Path, required=True)
    pp.add_argument("--tcn", type=Path, required=True)
    pp.add_argument("--config", type=Path, required=True, help="PILQR recipe (e.g. the --select-weights one)")
    pp.add_argument("--episodes", default=None, help="comma-separated (default: the TCN's held-out people)")
    pp.add_argument("--out", type=Path, default=None)
    sp = sub.add_parser("specificity")
    sp.add_argument("--dataset", type=Path, required=True)
    sp.add_argument("--tcn", type=Path, required=True)
    sp.add_argument("--episodes", default=None, help="comma-separated (default: the TCN's held-out people)")
    sp.add_argument("--n", type=int, default=20, help="displaced controllers per take")
    sp.add_argument("--out", type=Path, default=None, help="write the per-take numbers as JSON")
    a = ap.parse_args()
    if a.what == "reach":
        reach([float(v) for v in a.near_x.split(",")])
    elif a.what == "perfect-tracker":
        perfect_tracker(a.ckpts)
    elif a.what == "sync":
        sync(a.raw)
    elif a.what == "table7":
        table7(a.reports)
    elif a.what == "perturb":
        perturb(a.dataset, a.tcn, a.config, a.episodes, a.out)
    elif a.what == "specificity":
        specificity(a.dataset, a.tcn, a.episodes, a.n, a.out)
    else:
        reward(a.ckpts)


if __name__ == "__main__":
    main()
