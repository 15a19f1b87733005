"""The policy contract over every policy type: save → load → same outputs; wrong type; missing or
tampered weights; an observation without a feature key (mimic.policies.base)."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from mimic.errors import CheckpointError, ObservationError, UnknownNameError
from mimic.policies import POLICY_TYPES, load_policy
from mimic.policies.base import ActionPolicy, GoalPolicy, Policy

torch.set_num_threads(1)
rng = np.random.default_rng(0)


@dataclass
class Case:
    policy: Policy
    observation: dict[str, torch.Tensor]  # batched, B = 3


def _std() -> Any:
    from mimic.policies.correspondence.model import Standardiser

    return Standardiser(rng.normal(size=14), 1 + rng.random(14), rng.normal(size=7), 1 + rng.random(7))


def _state(n: int) -> dict[str, torch.Tensor]:
    return {"observation.state": torch.randn(3, n, generator=torch.Generator().manual_seed(1))}


def correspondence(model: str) -> Callable[[], Case]:
    def make() -> Case:
        from mimic.policies.correspondence.config import CorrespondenceConfig
        from mimic.policies.correspondence.kernels import KernelExpansionModel, LinearModel
        from mimic.policies.correspondence.mlp import MLPModel, build_torch
        from mimic.policies.correspondence.policy import CorrespondencePolicy

        if model == "linear":
            m: Any = LinearModel(rng.normal(size=(7, 14)), rng.normal(size=7))
        elif model == "mlp":
            m = MLPModel.from_torch(build_torch(2, 16), 2, 16, _std(), {})
        else:
            m = KernelExpansionModel(model, "rbf", 1 / 14, 0, 1.0, rng.normal(size=(9, 14)), rng.normal(size=(9, 7)),
                                     rng.normal(size=7), _std())  # fmt: skip
        return Case(CorrespondencePolicy(m, CorrespondenceConfig(model=model), {"arm": "right"}), _state(14))

    return make


def lerobot_correspondence() -> Case:
    from lerobot.configs.types import FeatureType, PolicyFeature

    from mimic.policies.lerobot_plugin.configuration_mimic_correspondence import MimicCorrespondenceConfig
    from mimic.policies.lerobot_plugin.modeling_mimic_correspondence import MimicCorrespondencePolicy

    cfg = MimicCorrespondenceConfig(
        depth=2, width=16, device="cpu",
        input_features={"observation.state": PolicyFeature(FeatureType.STATE, (14,))},
        output_features={"action": PolicyFeature(FeatureType.ACTION, (7,))},
    )  # fmt: skip
    stats = {"observation.state": {"mean": rng.normal(size=14), "std": 1 + rng.random(14)},
             "action": {"mean": rng.normal(size=7), "std": 1 + rng.random(7)}}  # fmt: skip
    return Case(_LeRobotAsPolicy(MimicCorrespondencePolicy(cfg, dataset_stats=stats)), _state(14))


class _LeRobotAsPolicy:
    """A LeRobot policy saved by its own save_pretrained; loaded back through mimic's load_policy."""

    type = "mimic_correspondence"

    def __init__(self, module: Any) -> None:
        self.module = module

    def save_pretrained(self, out_dir: str | Path) -> Path:
        self.module.save_pretrained(out_dir)
        return Path(out_dir)

    def reset(self) -> None:
        self.module.reset()

    def select_action(self, observation: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.module.select_action(observation)


def _mop_policy() -> Any:
    from mimic.policies.pilqr.config import PilqrConfig
    from mimic.policies.pilqr.lqr import LinearGaussianController
    from mimic.policies.pilqr.mop import LAYOUT
    from mimic.policies.pilqr.rollout import MopPolicy

    cfg = PilqrConfig()
    T, dX, dU = cfg.horizon, LAYOUT.dim, LAYOUT.n_joints
    ctrl = LinearGaussianController(
        rng.normal(size=(T, dU, dX)), rng.normal(size=(T, dU)), np.tile(np.eye(dU), (T, 1, 1))
    )
    return MopPolicy(
        ctrl, cfg, rng.normal(size=(T, LAYOUT.embed_dim)), "tcn-dir", 3, np.arange(T), {"motion": "scrub"}
    )


def pilqr() -> Case:
    from mimic.policies.pilqr.mop import LAYOUT
    from mimic.policies.pilqr.policy import PilqrPolicy

    return Case(PilqrPolicy(_mop_policy()), _state(LAYOUT.dim))


def lerobot_pilqr(tmp_path: Path) -> Case:
    from mimic.policies.lerobot_plugin.export import to_lerobot
    from mimic.policies.pilqr.mop import LAYOUT
    from mimic.policies.pilqr.policy import PilqrPolicy

    PilqrPolicy(_mop_policy()).save_pretrained(tmp_path / "mimic-layout")
    module = to_lerobot(tmp_path / "mimic-layout")
    wrapped = _LeRobotAsPolicy(module)
    wrapped.type = "mimic_pilqr"
    return Case(wrapped, _state(LAYOUT.dim))  # type: ignore[arg-type]


def tracking() -> Case:
    from mimic.policies.mop_tracking.policy import TrackingConfig, TrackingPolicy, expected_shapes

    t = {k: rng.normal(size=s) for k, s in expected_shapes(12).items()}
    return Case(TrackingPolicy(TrackingConfig("ds", 2), t, {"frames": 12}), _state(6))


def goal_ioc() -> Case:
    from mimic.policies.goal_ioc.model import GoalIOCModel
    from mimic.policies.goal_ioc.params import initial_params
    from mimic.policies.goal_ioc.policy import GoalIOCPolicy

    model = GoalIOCModel(initial_params(0.05), 0.05, 4.0, "goal", {"median_length": 20})
    obs = {"observation.eef_pos": torch.randn(3, 3, generator=torch.Generator().manual_seed(2)) * 0.1,
           "goal_positions": torch.randn(3, 12, generator=torch.Generator().manual_seed(3)) * 0.3}  # fmt: skip
    return Case(GoalIOCPolicy(model, extra={"dataset": "ds"}), obs)


def tcn() -> Case:
    from mimic.policies.tcn.config import TcnConfig
    from mimic.policies.tcn.model import TCN
    from mimic.policies.tcn.policy import TcnEmbedder

    torch.manual_seed(0)
    return Case(TcnEmbedder(TCN(TcnConfig(image_size=32)).eval(), {"alignment_val": 0.5}), {})


CASES: dict[str, Callable[..., Case]] = {
    "correspondence-linear": correspondence("linear"),
    "correspondence-mlp": correspondence("mlp"),
    "correspondence-svr-rbf": correspondence("svr-rbf"),
    "mimic_correspondence": lerobot_correspondence,
    "pilqr": pilqr,
    "mimic_pilqr": lerobot_pilqr,
    "mop-tracking": tracking,
    "goal-ioc": goal_ioc,
    "tcn": tcn,
}


def make_case(name: str, tmp_path: Path) -> Case:
    fn = CASES[name]
    return fn(tmp_path) if name == "mimic_pilqr" else fn()


def outputs(policy: Any, case: Case, steps: int = 3) -> list[np.ndarray]:
    """A few steps of the policy's output (action, posterior or embedding) after reset."""
    if not hasattr(policy, "reset"):
        frames = np.random.default_rng(4).integers(0, 255, (2, 32, 32, 3), dtype=np.uint8)
        return [policy.embed(frames)]
    policy.reset()
    act = policy.update if hasattr(policy, "update") else policy.select_action
    obs = dict(case.observation)
    out = []
    for _ in range(steps):
        out.append(act(obs).detach().cpu().numpy())
        key = next(iter(obs))
        obs[key] = obs[key] + 0.01  # the next observation
    return out


def test_every_registered_type_has_a_case():
    assert {n.split("-")[0] if n.startswith("correspondence-") else n for n in CASES} == set(
        POLICY_TYPES.names()
    )


@pytest.mark.parametrize("name", sorted(CASES))
def test_save_load_gives_the_same_outputs(name, tmp_path):
    case = make_case(name, tmp_path)
    out = case.policy.save_pretrained(tmp_path / "ckpt")
    assert json.loads((Path(out) / "config.json").read_text())["type"] == case.policy.type
    assert (Path(out) / "model.safetensors").is_file()
    loaded = load_policy(out)
    assert isinstance(loaded, Policy) and loaded.type in (case.policy.type, name.removeprefix("mimic_"))
    if case.observation and "eef_pos" not in next(iter(case.observation)):
        assert isinstance(loaded, ActionPolicy)
    before, after = outputs(case.policy, case), outputs(loaded, case)
    for a, b in zip(before, after, strict=True):
        assert a.shape[0] == (3 if case.observation else 2)
        np.testing.assert_allclose(b, a, rtol=1e-5, atol=1e-5)
    if name == "goal-ioc":
        assert isinstance(loaded, GoalPolicy)
        np.testing.assert_allclose(after[-1].sum(axis=1), 1.0, atol=1e-6)  # a posterior


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_folder_of_another_type_is_refused(name, tmp_path):
    case = make_case(name, tmp_path)
    out = case.policy.save_pretrained(tmp_path / "ckpt")
    other = "tcn" if case.policy.type != "tcn" else "pilqr"
    with pytest.raises(CheckpointError, match=repr(other)):
        load_policy(out, expected=(other,))
    cls = POLICY_TYPES.load(other)
    with pytest.raises(CheckpointError, match=r"type|kind"):
        cls.from_pretrained(out)
    doc = json.loads((Path(out) / "config.json").read_text())
    doc["type"] = "no-such-type"
    (Path(out) / "config.json").write_text(json.dumps(doc))
    with pytest.raises(UnknownNameError, match=r"no-such-type.*known: correspondence, goal-ioc"):
        load_policy(out)


@pytest.mark.parametrize("name", sorted(CASES))
def test_missing_or_tampered_weights_are_named(name, tmp_path):
    case = make_case(name, tmp_path)
    out = Path(case.policy.save_pretrained(tmp_path / "ckpt"))
    weights = out / "model.safetensors"
    data = weights.read_bytes()
    weights.write_bytes(data[: len(data) // 2])  # truncated
    with pytest.raises(CheckpointError, match=r"model\.safetensors"):
        load_policy(out)
    weights.unlink()
    with pytest.raises(CheckpointError, match=r"model\.safetensors"):
        load_policy(out)
    flipped = bytearray(data)  # config.json records the file's SHA-256 (both layouts)
    flipped[-1] ^= 0xFF  # a changed weight, still a readable file
    weights.write_bytes(bytes(flipped))
    with pytest.raises(CheckpointError, match="changed after it was saved"):
        load_policy(out)


@pytest.mark.parametrize("name", sorted(n for n in CASES if not n.startswith("mimic_") and n != "tcn"))
def test_an_observation_without_a_feature_key_is_named(name, tmp_path):
    case = make_case(name, tmp_path)
    policy: Any = case.policy
    act = policy.update if hasattr(policy, "update") else policy.select_action
    policy.reset()
    for key in case.observation:
        obs = {k: v for k, v in case.observation.items() if k != key}
        with pytest.raises(ObservationError, match=f"policy type {policy.type!r}: .*{key!r}"):
            policy.reset()
            act(obs)
    wrong = {k: v[:, :-1] for k, v in case.observation.items()}
    with pytest.raises(ObservationError, match="has shape"):
        policy.reset()
        act(wrong)


def test_a_calibrated_correspondence_policy_normalises_its_inputs(tmp_path):
    """A ``--calibrated`` model takes body-normalised inputs: ``select_action`` needs the session's
    ``observation.calibration`` and equals the model on the normalised state."""
    from mimic.errors import ObservationError
    from mimic.policies.correspondence.config import CorrespondenceConfig
    from mimic.policies.correspondence.kernels import LinearModel
    from mimic.policies.correspondence.policy import CorrespondencePolicy
    from mimic.sources.vive_calibration import normalise_state

    m = LinearModel(rng.normal(size=(7, 14)), rng.normal(size=7))
    policy = CorrespondencePolicy(m, CorrespondenceConfig(model="linear", calibrated=True), {"arm": "right"})
    policy.save_pretrained(tmp_path / "cal")
    loaded = load_policy(tmp_path / "cal")
    obs = _state(14)
    with pytest.raises(ObservationError, match=r"observation\.calibration"):
        loaded.select_action(obs)
    cal = torch.tensor(
        [[0.0, 0.19, 1.45, 0.62, 0.1]] * 3, dtype=torch.float64
    )  # x, half width, z, reach, yaw
    got = loaded.select_action(obs | {"observation.calibration": cal}).numpy()
    want = m.predict(normalise_state(obs["observation.state"].numpy().astype(np.float64), cal.numpy()))
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)
    raw = CorrespondencePolicy(m, CorrespondenceConfig(model="linear"), {"arm": "right"})
    assert not np.allclose(raw.select_action(obs).numpy(), got)  # the normalisation changed the inputs
