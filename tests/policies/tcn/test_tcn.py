"""TCN: spatial softmax as math, triplet loss, training on synthetic two-view takes, alignment vs chance."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from mimic.errors import ConfigError, DatasetError
from mimic.policies.tcn.config import TcnConfig
from mimic.policies.tcn.data import Take, TripletSampler, split_by_demonstrator
from mimic.policies.tcn.embed import alignment, embed_frames, load_tcn, save_tcn, takes_alignment
from mimic.policies.tcn.model import TCN, SpatialSoftmax, triplet_loss
from mimic.policies.tcn.train import train_tcn

SIZE = 32


def _render(
    points: np.ndarray, H: np.ndarray, bg: tuple[int, int, int], colour: tuple[int, int, int]
) -> np.ndarray:
    """A blob at floor points (T, 2) in [0, 1]² seen through the homography H, on a textured floor."""
    frames = []
    corners = np.float32([[0, 0], [1, 0], [1, 1], [0, 1]]).reshape(-1, 1, 2)
    for p in points:
        img = np.full((SIZE, SIZE, 3), bg, np.uint8)
        box = cv2.perspectiveTransform(corners, H).reshape(-1, 2).astype(np.int32)
        cv2.polylines(img, [box], True, (230, 200, 0), 1)
        c = cv2.perspectiveTransform(p.reshape(1, 1, 2).astype(np.float32), H).reshape(2)
        cv2.circle(img, (round(float(c[0])), round(float(c[1]))), 3, colour, -1)
        frames.append(img)
    return np.stack(frames)


def _takes(n_people: int, T: int = 60, fps: float = 10.0) -> list[Take]:
    """Each 'demonstrator' moves the blob along its own smooth path; two fixed, different views."""
    s = SIZE
    H3 = cv2.getPerspectiveTransform(
        np.float32([[0, 0], [1, 0], [1, 1], [0, 1]]), np.float32([[6, 8], [26, 8], [30, 28], [2, 28]])
    )
    H1 = cv2.getPerspectiveTransform(
        np.float32([[0, 0], [1, 0], [1, 1], [0, 1]]),
        np.float32([[s - 4, 2], [s - 2, s - 3], [3, s - 2], [1, 4]]),
    )
    takes = []
    for i in range(n_people):
        rng = np.random.default_rng(100 + i)
        t = np.linspace(0, 1, T)
        f1, f2, ph = rng.uniform(0.6, 1.2), rng.uniform(0.5, 1.0), rng.uniform(0, np.pi)
        path = np.stack(
            [
                0.5 + 0.4 * np.sin(2 * np.pi * f1 * t + ph),
                0.15 + 0.7 * t ** rng.uniform(0.8, 1.2) + 0.05 * np.sin(2 * np.pi * f2 * t),
            ],
            1,
        )
        colour = tuple(int(c) for c in rng.integers(60, 255, 3))
        third = _render(path, H3, (40, 90, 40), colour)
        first = _render(path, H1, (70, 60, 50), colour)
        takes.append(Take(third, first, fps, f"person-{i}", "scrub", i))
    return takes


def test_spatial_softmax_finds_the_peak_of_a_feature_map():
    ss = SpatialSoftmax()
    a = torch.full((1, 2, 9, 11), -50.0)
    a[0, 0, 2, 8] = 50.0  # row 2 of 9 → y = -0.5; col 8 of 11 → x = 0.6
    a[0, 1, 6, 1] = 50.0
    out = ss(a)[0]
    np.testing.assert_allclose(out.detach().numpy(), [0.6, -0.8, -0.5, 0.5], atol=1e-5)


def test_triplet_loss_is_the_hinge_of_eq_4_1():
    a, p, n = torch.tensor([[0.0, 0.0]]), torch.tensor([[1.0, 0.0]]), torch.tensor([[0.0, 2.0]])
    assert float(triplet_loss(a, p, n, 0.2)) == 0.0  # 1 + 0.2 < 4
    assert float(triplet_loss(a, n, p, 0.2)) == pytest.approx(4 - 1 + 0.2)


def test_the_pull_term_adds_the_mean_positive_distance_and_its_gradient():
    """positive_weight w adds w * mean ||a - p||^2 whether or not the hinge is active, and its
    gradient with respect to the positive is -2 w (a - p) / batch (checked by autograd against the
    closed form); w = 0 is eq. 4.1 exactly."""
    a = torch.tensor([[0.0, 0.0], [1.0, 1.0]])
    p = torch.tensor([[1.0, 0.0], [1.0, 3.0]], requires_grad=True)
    n = torch.tensor([[0.0, 3.0], [1.0, 2.0]])
    hinge = float(
        triplet_loss(a, p.detach(), n, 0.2)
    )  # row 0 inactive (1 + 0.2 < 9), row 1 active (4 - 1 + 0.2)
    assert hinge == pytest.approx((4 - 1 + 0.2) / 2)
    loss = triplet_loss(a, p, n, 0.2, positive_weight=0.5)
    assert float(loss.detach()) == pytest.approx(hinge + 0.5 * (1 + 4) / 2)
    loss.backward()
    hinge_grad = torch.tensor([[0.0, 0.0], [0.0, 2 * (3 - 1) / 2]])  # d/dp of (d_ap - d_an) / 2, row 1 only
    pull_grad = -2 * 0.5 * (a - p.detach()) / 2
    np.testing.assert_allclose(p.grad.numpy(), (hinge_grad + pull_grad).numpy(), atol=1e-6)
    for bad in (-0.1, float("nan")):
        with pytest.raises(ConfigError, match="positive_weight must be a finite number >= 0"):
            TcnConfig(positive_weight=bad)


def test_negatives_are_at_least_the_gap_away():
    T = 40
    stamp = np.arange(T, dtype=np.uint8)[:, None, None, None] * np.ones(
        (1, 4, 4, 3), np.uint8
    )  # pixel = frame index
    takes = [Take(stamp + 100 * i, stamp + 100 * i + 50, 10.0, f"p{i}", "scrub", i) for i in range(2)]
    a, p, n = TripletSampler(takes, gap_s=1.0, seed=0).sample(300)
    ta, tp, tn = (x[:, 0, 0, 0].astype(int) for x in (a, p, n))
    assert np.all(tp - ta == 50)  # positive: the other view, same time, same take
    assert np.all((tn - tp) // 100 == 0) or np.all((tn >= 50) & (tn < 50 + T) | (tn >= 150))
    assert np.abs((tn % 100) - (tp % 100)).min() == 10  # ≥ 1 s at 10 fps, and the bound is reached
    assert np.all(np.abs((tn % 100) - (tp % 100)) >= 10)


def test_alignment_and_chance_on_known_embeddings():
    e = np.arange(10, dtype=float)[:, None]
    assert alignment(e, e, k=0) == (1.0, pytest.approx(0.1))
    acc, chance = alignment(e, e[::-1], k=1)
    assert acc == pytest.approx(0.2) and chance == pytest.approx(28 / 100)  # |9 − 2t| ≤ 1: t = 4, 5


def test_training_lowers_the_loss_and_aligns_held_out_views_above_chance(tmp_path):
    torch.set_num_threads(1)
    takes = _takes(8)
    train, val = split_by_demonstrator(takes, 0.25, seed=0)
    assert {t.demonstrator for t in train}.isdisjoint({t.demonstrator for t in val})
    cfg = TcnConfig(image_size=SIZE, steps=250, batch_size=16, lr=1e-3, align_k=3)
    untrained_acc, chance = takes_alignment(TCN(cfg).eval(), val, cfg.align_k)
    model, losses = train_tcn(train, cfg, progress=False)
    assert np.mean(losses[-30:]) < 0.5 * np.mean(losses[:30])
    acc, chance = takes_alignment(model, val, cfg.align_k)
    assert acc > max(2.5 * chance, untrained_acc + 0.15)
    # the checkpoint round trip gives the same embeddings (safetensors + JSON)
    save_tcn(tmp_path / "tcn", model, {"alignment_val": acc})
    again = load_tcn(tmp_path / "tcn")
    np.testing.assert_allclose(
        embed_frames(again, val[0].third), embed_frames(model, val[0].third), atol=1e-6
    )


def test_inception_backbone_loads_a_local_safetensors_weights_file(tmp_path):
    from safetensors.torch import save_file
    from torchvision.models import inception_v3

    torch.manual_seed(0)
    net = inception_v3(weights=None, aux_logits=True, init_weights=False)
    path = tmp_path / "inception_v3.safetensors"
    save_file({k: v.contiguous() for k, v in net.state_dict().items()}, str(path))
    cfg = TcnConfig(backbone="inception", image_size=75)
    model = TCN(cfg, backbone_weights=path).eval()
    w = model.backbone.layers[0].conv.weight
    assert torch.equal(w, net.Conv2d_1a_3x3.conv.weight)
    assert not w.requires_grad  # frozen by default
    out = embed_frames(model, np.zeros((2, 75, 75, 3), np.uint8))
    assert out.shape == (2, 32) and np.allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-5)
    from mimic.errors import CheckpointError

    (tmp_path / "bad.safetensors").write_bytes(b"not safetensors")
    with pytest.raises(CheckpointError, match=r"bad\.safetensors"):
        TCN(cfg, backbone_weights=tmp_path / "bad.safetensors")


def test_triplets_draw_positive_and_negative_from_one_view_of_several():
    T = 40
    stamp = np.arange(T, dtype=np.uint8)[:, None, None, None] * np.ones((1, 4, 4, 3), np.uint8)
    take = Take(stamp, stamp + 100, 10.0, "p0", "scrub", 0, robot_first=stamp + 200)
    a, p, n = TripletSampler([take], 1.0, 0, ["first_person", "robot_first_person"]).sample(400)
    ta, tp, tn = (x[:, 0, 0, 0].astype(int) for x in (a, p, n))
    assert np.all(tp % 100 == ta)  # the positive shows the anchor's instant
    assert np.all(tp // 100 == tn // 100)  # the negative comes from the positive's view
    assert 0.4 < np.mean(tp // 100 == 2) < 0.6  # both views are drawn, about equally
    with pytest.raises(DatasetError, match="robot_first_person"):
        TripletSampler([Take(stamp, stamp, 10.0, "p1", "scrub", 1)], 1.0, 0, ["robot_first_person"])
    # a take without robot frames draws from the views it has
    plain = Take(stamp, stamp + 100, 10.0, "p1", "scrub", 1)
    _, p2, _ = TripletSampler([plain], 1.0, 0, ["first_person", "robot_first_person"]).sample(50)
    assert np.all(p2[:, 0, 0, 0] // 100 == 1)


def test_a_tcn_checkpoint_of_another_image_size_or_view_set_is_refused(tmp_path):
    import json

    from mimic.errors import CheckpointError, ConfigError
    from mimic.policies.pilqr.mop import MopEnvFactory

    save_tcn(tmp_path / "tcn", TCN(TcnConfig(image_size=SIZE)), {})
    with pytest.raises(CheckpointError, match=r"image_size = 32.*rendered at 48x48"):
        load_tcn(tmp_path / "tcn", image_size=48)
    with pytest.raises(CheckpointError, match="image_size = 32"):
        MopEnvFactory(str(tmp_path / "tcn"), horizon=4, control_hz=10.0, image_size=48)
    assert load_tcn(tmp_path / "tcn", image_size=SIZE).cfg.image_size == SIZE
    cfg_file = tmp_path / "tcn" / "config.json"
    doc = json.loads(cfg_file.read_text())
    doc["config"]["views"] = ["third_person", "mast"]
    cfg_file.write_text(json.dumps(doc))
    with pytest.raises(ConfigError, match=r"config\.json.*views.*'mast'"):
        load_tcn(tmp_path / "tcn")


def test_robot_views_are_strided_cut_to_the_take_and_cached_per_dataset(tmp_path):
    from safetensors.numpy import save_file

    from mimic.errors import CheckpointError
    from mimic.policies.tcn.robot_views import _read, with_robot_views

    stamp = np.arange(50, dtype=np.uint8)[:, None, None, None] * np.ones((1, 4, 4, 3), np.uint8)
    take = Take(stamp[::2][:20], stamp[::2][:20], 15.0, "p0", "scrub", 7)  # 20 kept frames of 50
    (got,) = with_robot_views([take], {7: stamp + 100}, stride=2)
    np.testing.assert_array_equal(got.robot_first[:, 0, 0, 0], np.arange(0, 40, 2) + 100)  # frame t ↔ t
    path = tmp_path / "episode_000007_4px.safetensors"
    save_file(
        {"frames": stamp}, str(path), metadata={"dataset": str((tmp_path / "a").resolve()), "size": "4"}
    )
    np.testing.assert_array_equal(_read(path, tmp_path / "a", 7, 4, None), stamp)
    with pytest.raises(CheckpointError, match="cached robot views of dataset"):
        _read(path, tmp_path / "b", 7, 4, None)


def test_spatial_negatives_come_from_an_offset_run_at_the_same_instant():
    """With spatial_negatives = 1 a robot-view triplet's negative is an offset run's frame at the anchor's
    instant; the human head-camera triplets keep time negatives; 0 draws exactly as before."""
    from mimic.policies.tcn.robot_views import with_robot_views

    T = 40
    stamp = np.arange(T, dtype=np.uint8)[:, None, None, None] * np.ones((1, 4, 4, 3), np.uint8)
    offsets = np.stack([stamp + 150, stamp + 180])  # two offset runs, values 150+t and 180+t
    take = with_robot_views(
        [Take(stamp, stamp + 100, 10.0, "p0", "scrub", 0)], {0: stamp + 200}, 1, {0: offsets}
    )[0]
    assert take.robot_offsets is not None and take.robot_offsets.shape == (2, T, 4, 4, 3)
    views = ["first_person", "robot_first_person"]
    a, p, n = TripletSampler([take], 1.0, 0, views, spatial=1.0).sample(400)
    ta, tp, tn = (x[:, 0, 0, 0].astype(int) for x in (a, p, n))
    robot = tp >= 200
    assert 0.4 < robot.mean() < 0.6
    assert np.all(np.isin(tn[robot] - ta[robot], [150, 180]))  # same instant, an offset run
    assert set(tn[robot] - ta[robot]) == {150, 180}  # both runs drawn
    human = ~robot
    assert np.all((tn[human] >= 100) & (tn[human] < 200)) and np.all(np.abs(tn[human] - tp[human]) >= 10)
    plain = [Take(stamp, stamp + 100, 10.0, "p0", "scrub", 0, robot_first=stamp + 200)]
    for x, y in zip(
        TripletSampler(plain, 1.0, 3, views).sample(50),
        TripletSampler(plain, 1.0, 3, views, spatial=0.0).sample(50),
        strict=True,
    ):
        np.testing.assert_array_equal(x, y)
    with pytest.raises(ConfigError, match="spatial_negatives > 0 needs robot_first_person"):
        TcnConfig(spatial_negatives=0.5)


def test_offset_runs_come_in_fours_per_size_and_a_cache_of_other_sizes_is_refused(tmp_path):
    from safetensors.numpy import save_file

    from mimic.errors import CheckpointError
    from mimic.policies.tcn.robot_views import OFFSETS_M, _offsets_tag, _read, offsets_m

    assert OFFSETS_M == ((0.15, 0.0), (-0.15, 0.0), (0.0, 0.15), (0.0, -0.15))
    both = offsets_m([0.05, 0.15])
    assert both[:4] == ((0.05, 0.0), (-0.05, 0.0), (0.0, 0.05), (0.0, -0.05)) and both[4:] == OFFSETS_M
    assert _offsets_tag([0.15]) == "" and _offsets_tag([0.05, 0.15]) == "_5cm_15cm"
    frames = np.zeros((8, 3, 4, 4, 3), np.uint8)
    path = tmp_path / "episode_000000_4px_offsets_5cm_15cm.safetensors"
    meta = {"dataset": str((tmp_path / "a").resolve()), "size": "4", "offsets_m": "[0.05, 0.15]"}
    save_file({"frames": frames}, str(path), metadata=meta)
    assert _read(path, tmp_path / "a", 0, 4, [0.05, 0.15]).shape == (8, 3, 4, 4, 3)
    with pytest.raises(CheckpointError, match=r"offset runs of sizes \[0.05, 0.15\] m, expected \[0.05\] m"):
        _read(path, tmp_path / "a", 0, 4, [0.05])
    for bad in ([], [0.05, 0.05], [0.0], [0.6], [float("inf")]):
        with pytest.raises(ConfigError, match="spatial_offsets_m must be distinct sizes in"):
            TcnConfig(spatial_offsets_m=bad)
