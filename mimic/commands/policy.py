"""`mimic policy info DIR` / `mimic policy export DIR OUT`: look into and convert policy checkpoints.

``info`` prints a checkpoint folder's type (the ``"type"`` of its ``config.json``), its config and
tensors, for every policy type :func:`mimic.policies.load_policy` knows. ``export`` writes a mimic
correspondence or PILQR checkpoint as a LeRobot policy folder (``mimic_correspondence`` /
``mimic_pilqr``: config, weights and processors) for ``lerobot-eval --policy.path=OUT``. Neither
writes a run log (they read checkpoints; ``export`` writes only ``OUT``).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path

from safetensors import safe_open

from mimic.errors import CheckpointError, ConfigError
from mimic.policies import POLICY_TYPES, load_policy
from mimic.policies.checkpoint import TENSORS_FILE, read_json
from mimic.policies.lerobot_plugin.export import export_lerobot
from mimic.policies.registry import policy_type


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    info = sub.add_parser("info", help="type, config and tensors of a checkpoint folder")
    info.add_argument("dir", type=Path, help="checkpoint folder (config.json + model.safetensors)")
    exp = sub.add_parser("export", help="a correspondence or PILQR checkpoint as a LeRobot policy folder")
    exp.add_argument("dir", type=Path, help="mimic checkpoint folder (type correspondence or pilqr)")
    exp.add_argument("out", type=Path, help="LeRobot policy folder to write (must not exist)")
    parser.epilog = "policy types:\n" + POLICY_TYPES.describe()
    parser.formatter_class = argparse.RawDescriptionHelpFormatter


def run(args: argparse.Namespace) -> int:
    return info(args.dir) if args.action == "info" else export(args.dir, args.out)


def info(ckpt: Path) -> int:
    policy = load_policy(ckpt)  # checks the type, the tensors and the hash
    doc = read_json(ckpt)
    with safe_open(str(ckpt / TENSORS_FILE), framework="numpy") as f:
        shapes = {k: list(f.get_slice(k).get_shape()) for k in f.keys()}  # noqa: SIM118 (safe_open has no __iter__)
    print(f"{ckpt}: type {policy_type(ckpt)!r} (loads as {type(policy).__name__})")
    print(json.dumps(doc.get("config", doc), indent=2, default=str)[:4000])
    for k, s in sorted(shapes.items()):
        print(f"  {k}: {s}")
    return 0


def export(ckpt: Path, out: Path) -> int:

    if out.exists():
        raise ConfigError(f"{out} exists; export writes a new folder (nothing was changed)")
    kind = policy_type(ckpt)
    if kind not in ("correspondence", "pilqr"):
        raise CheckpointError(f"{ckpt}: a {kind!r} checkpoint; LeRobot export takes correspondence or pilqr")
    export_lerobot(ckpt, out)
    print(f"policy export: {ckpt} ({kind}) -> {out} (LeRobot type mimic_{kind})")
    return 0
