"""Push/pull against a real S3-compatible server (moto's, on loopback) and file:// URLs.

No client is mocked: s3fs talks HTTP to ``moto.server.ThreadedMotoServer`` on 127.0.0.1. The Hub
path has no local server here, so only its argument handling (repo id, endpoint, token, revision tag)
and its offline error are tested.
"""

from __future__ import annotations

import hashlib
import json
import logging
import shutil
import socket
from pathlib import Path

import numpy as np
import pytest

from mimic.data import hub
from mimic.errors import DatasetError, MimicError, ValidationError

BUCKET = "mimic-test"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def s3_endpoint():
    """A moto S3 server on a free loopback port with one bucket; dummy credentials in the env."""
    from moto.server import ThreadedMotoServer

    mp = pytest.MonkeyPatch()
    for k, v in {
        "AWS_ACCESS_KEY_ID": "testing",
        "AWS_SECRET_ACCESS_KEY": "testing",
        "AWS_DEFAULT_REGION": "us-east-1",
    }.items():
        mp.setenv(k, v)
    mp.delenv("AWS_ENDPOINT_URL", raising=False)
    mp.delenv("AWS_ENDPOINT_URL_S3", raising=False)
    logging.getLogger("werkzeug").setLevel(logging.ERROR)
    port = _free_port()
    server = ThreadedMotoServer(ip_address="127.0.0.1", port=port, verbose=False)
    server.start()
    url = f"http://127.0.0.1:{port}"
    fs, _ = hub.open_fs(f"s3://{BUCKET}", url, {})
    fs.mkdir(BUCKET)
    yield url
    server.stop()
    mp.undo()


def _make_dataset(root: Path, seed: int) -> Path:
    """Two short episodes: a 3-D state, a 3-D action and one 16x16 camera (video)."""
    from mimic.data.recorder import Recorder
    from mimic.data.spec import DatasetSpec, image, vector

    names = ["j0", "j1", "j2"]
    spec = DatasetSpec(
        "test-hub",
        10,
        {
            "observation.state": vector(names),
            "action": vector(names),
            "observation.images.cam": image(16, 16),
        },
    )
    rng = np.random.default_rng(seed)
    with Recorder(root, spec) as rec:
        for ep in range(2):
            for i in range(8):
                rec.add_frame(
                    {
                        "observation.state": rng.normal(size=3).astype(np.float32),
                        "action": np.full(3, ep + i / 10, np.float32),
                        "observation.images.cam": np.full((16, 16, 3), 20 * i, np.uint8),
                        "task": "wave",
                    }
                )
            rec.save_episode({"seed": ep})
    return root


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    return _make_dataset(tmp_path_factory.mktemp("hub") / "ds", seed=0)


def _digests(root: Path) -> dict[str, str]:
    return {
        p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file() and p.name not in (hub.MANIFEST, ".mimic.lock")
    }


def _pushed_bytes(root: Path) -> int:
    return sum(
        len(b)
        for b in (
            p.read_bytes()
            for p in root.rglob("*")
            if p.is_file() and "images" not in p.parts and p.name != ".mimic.lock"
        )
    )


def _s3(url: str):
    return hub.open_fs(f"s3://{BUCKET}", url, {})[0]


def test_s3_round_trip_is_bit_identical_and_loads(dataset, s3_endpoint, tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    n = len(_digests(dataset))
    sent = hub.push(dataset, f"s3://{BUCKET}/rt", endpoint_url=s3_endpoint, progress=False, command="dataset")
    assert (sent["files"], sent["skipped"]) == (n, 0)
    assert sent["bytes"] == _pushed_bytes(dataset)
    manifest = json.loads(_s3(s3_endpoint).cat_file(f"{BUCKET}/rt/{hub.MANIFEST}"))
    assert {f["path"]: f["sha256"] for f in manifest["files"]} == _digests(dataset)

    out = tmp_path / "pulled"
    got = hub.pull(f"s3://{BUCKET}/rt", out, endpoint_url=s3_endpoint, progress=False)
    assert (got["files"], got["skipped"], got["bytes"]) == (n, 0, sent["bytes"])
    assert _digests(out) == _digests(dataset)
    a, b = LeRobotDataset("local/a", root=dataset), LeRobotDataset("local/b", root=out)
    assert len(a) == len(b) == 16
    np.testing.assert_array_equal(a[11]["observation.state"].numpy(), b[11]["observation.state"].numpy())
    np.testing.assert_array_equal(
        a[11]["observation.images.cam"].numpy(), b[11]["observation.images.cam"].numpy()
    )

    again = hub.pull(f"s3://{BUCKET}/rt", out, endpoint_url=s3_endpoint, progress=False)
    assert (again["files"], again["bytes"], again["skipped"]) == (0, 0, n)
    repush = hub.push(dataset, f"s3://{BUCKET}/rt", endpoint_url=s3_endpoint, progress=False)
    assert (repush["files"], repush["skipped"]) == (0, n)


def test_endpoint_from_environment(dataset, s3_endpoint, tmp_path, monkeypatch):
    monkeypatch.setenv("AWS_ENDPOINT_URL", s3_endpoint)
    hub.push(dataset, f"s3://{BUCKET}/env", progress=False)
    got = hub.pull(f"s3://{BUCKET}/env", tmp_path / "o", progress=False)
    assert got["files"] == len(_digests(dataset)) and _digests(tmp_path / "o") == _digests(dataset)


def test_tampered_file_is_named_and_target_does_not_look_complete(dataset, s3_endpoint, tmp_path):
    hub.push(dataset, f"s3://{BUCKET}/tamper", endpoint_url=s3_endpoint, progress=False)
    fs, victim = _s3(s3_endpoint), "data/chunk-000/file-001.parquet"
    body = bytearray(fs.cat_file(f"{BUCKET}/tamper/{victim}"))
    body[len(body) // 2] ^= 0xFF  # same size, one flipped byte
    fs.pipe_file(f"{BUCKET}/tamper/{victim}", bytes(body))
    out = tmp_path / "t"
    with pytest.raises(
        DatasetError, match=rf"checksum mismatch for s3://{BUCKET}/tamper/{victim}: .* sha256 [0-9a-f]{{64}}"
    ):
        hub.pull(f"s3://{BUCKET}/tamper", out, endpoint_url=s3_endpoint, progress=False)
    assert not (out / hub.INFO).exists() and not (out / hub.MANIFEST).exists()
    assert not (out / victim).exists() and not (out / (victim + ".part")).exists()


def _put_manifest(fs, prefix: str, files: list[dict]) -> None:
    doc = {"format": hub.MANIFEST_FORMAT, "version": hub.MANIFEST_VERSION, "files": files}
    fs.pipe_file(f"{BUCKET}/{prefix}/{hub.MANIFEST}", json.dumps(doc).encode())


def test_manifest_paths_outside_the_target_are_refused(s3_endpoint, tmp_path):
    fs, sha = _s3(s3_endpoint), "0" * 64
    outside = tmp_path / "outside"
    outside.mkdir()
    target = tmp_path / "target"
    target.mkdir()
    (target / "link").symlink_to(outside)
    evil = ["../evil", "/etc/passwd", "a/./b", "meta\\info.json", "link/x", "a//b"]
    _put_manifest(
        fs,
        "evil",
        [{"path": p, "size": 1, "sha256": sha} for p in evil]
        + [{"path": "ok.bin", "size": -1, "sha256": "xyz"}],
    )
    with pytest.raises(ValidationError) as err:
        hub.pull(f"s3://{BUCKET}/evil", target, endpoint_url=s3_endpoint, progress=False)
    msg = str(err.value)
    assert f"{len(evil) + 3} problem(s)" in msg and "the manifest lists no meta/info.json" in msg
    for p in evil:
        assert repr(p) in msg
    assert "size -1 is not a byte count" in msg and "sha256 'xyz'" in msg
    assert not (tmp_path / "evil").exists() and list(outside.iterdir()) == []


def test_interrupted_pull_resumes_and_fetches_only_what_is_missing(dataset, s3_endpoint, tmp_path):
    src = f"s3://{BUCKET}/resume"
    hub.push(dataset, src, endpoint_url=s3_endpoint, progress=False)
    files = sorted(_digests(dataset))
    out = tmp_path / "r"
    # a first pull dies half-way: simulate its leftovers exactly (its marker, complete files, one .part,
    # one bad file)
    kept, partial, broken = files[: len(files) // 2], files[-2], files[-1]
    out.mkdir()
    hub.write_pull_marker(out, src, _s3(s3_endpoint).cat_file(f"{BUCKET}/resume/{hub.MANIFEST}"))
    for rel in [*kept, broken]:
        (out / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(dataset / rel, out / rel)
    (out / broken).write_bytes(b"garbage" + (dataset / broken).read_bytes()[7:])
    half = (dataset / partial).read_bytes()[: (dataset / partial).stat().st_size // 2]
    (out / partial).parent.mkdir(parents=True, exist_ok=True)
    (out / (partial + ".part")).write_bytes(half)
    missing = [f for f in files if f not in kept and f not in (partial, broken)]
    info_kept = hub.INFO in kept

    got = hub.pull(src, out, endpoint_url=s3_endpoint, progress=False)
    size = lambda rel: (dataset / rel).stat().st_size  # noqa: E731
    want_bytes = sum(size(f) for f in [*missing, broken]) + size(partial) - len(half)
    assert got["bytes"] == want_bytes
    assert got["files"] == len(missing) + 2 + int(info_kept)  # info.json is set aside and renamed back
    assert _digests(out) == _digests(dataset) and not list(out.rglob("*.part"))


def test_corrupt_part_is_refetched_from_zero(dataset, s3_endpoint, tmp_path):
    src, rel = f"s3://{BUCKET}/part", "meta/stats.json"
    hub.push(dataset, src, endpoint_url=s3_endpoint, progress=False)
    out = tmp_path / "p"
    (out / "meta").mkdir(parents=True)
    (out / (rel + ".part")).write_bytes(b"not the right prefix")
    hub.pull(src, out, endpoint_url=s3_endpoint, progress=False)
    assert _digests(out) == _digests(dataset)


def test_pull_that_fails_midway_then_completes(dataset, s3_endpoint, tmp_path):
    src, fs = f"s3://{BUCKET}/mid", _s3(s3_endpoint)
    hub.push(dataset, src, endpoint_url=s3_endpoint, progress=False)
    victim = "videos/observation.images.cam/chunk-000/file-001.mp4"
    body = fs.cat_file(f"{BUCKET}/mid/{victim}")
    fs.rm_file(f"{BUCKET}/mid/{victim}")
    out = tmp_path / "m"
    with pytest.raises(DatasetError, match=f"{victim} is listed in the manifest but missing at the source"):
        hub.pull(src, out, endpoint_url=s3_endpoint, progress=False)
    assert not (out / hub.INFO).exists() and not (out / hub.MANIFEST).exists()
    done_before = len(
        [p for p in out.rglob("*") if p.is_file() and p.name not in (".mimic.lock", hub.PULL_MARKER)]
    )
    fs.pipe_file(f"{BUCKET}/mid/{victim}", body)
    got = hub.pull(src, out, endpoint_url=s3_endpoint, progress=False)
    assert got["skipped"] == done_before and _digests(out) == _digests(dataset)


def test_foreign_target_and_missing_manifest_are_refused(dataset, s3_endpoint, tmp_path):
    src = f"s3://{BUCKET}/foreign"
    hub.push(dataset, src, endpoint_url=s3_endpoint, progress=False)
    (tmp_path / "f").mkdir()
    (tmp_path / "f" / "notes.txt").write_text("mine")
    with pytest.raises(DatasetError, match=r"1 file\(s\) are not in the manifest \(notes.txt\)"):
        hub.pull(src, tmp_path / "f", endpoint_url=s3_endpoint, progress=False)
    with pytest.raises(DatasetError, match=f"s3://{BUCKET}/nothing has no mimic-manifest.json"):
        hub.pull(f"s3://{BUCKET}/nothing", tmp_path / "n", endpoint_url=s3_endpoint, progress=False)


def test_pull_never_replaces_a_different_dataset(dataset, tmp_path):
    """A dataset with the same LeRobot file names but other contents is refused, untouched;
    ``force`` moves it aside (kept whole) and pulls into a fresh folder."""
    src = f"file://{tmp_path / 'store' / 'a'}"
    hub.push(dataset, src, progress=False)
    other = _make_dataset(tmp_path / "other", seed=1)
    before = _digests(other)
    assert set(before) & set(_digests(dataset))  # same file names: the case the old check missed
    with pytest.raises(DatasetError) as err:
        hub.pull(src, other, progress=False)
    msg = str(err.value)
    assert f"cannot pull {src} into {other}" in msg and "holds a different dataset" in msg
    assert "file(s) differ from the source's manifest" in msg and "Nothing was changed" in msg
    assert _digests(other) == before and not (other / hub.PULL_MARKER).exists()
    stats = hub.pull(src, other, progress=False, force=True)
    aside = Path(stats["moved_aside"])
    assert aside.parent == other.parent and aside.name.startswith("other.replaced-")
    assert _digests(aside) == before and _digests(other) == _digests(dataset)
    assert hub.pull(src, other, progress=False)["skipped"] > 0  # a re-pull of the same is fine


def test_cli_pull_over_another_dataset_exits_non_zero(dataset, tmp_path, capsys):
    from mimic.cli import main

    src = f"file://{tmp_path / 'a'}"
    hub.push(dataset, src, progress=False)
    other = _make_dataset(tmp_path / "other", seed=1)
    before = _digests(other)
    assert main(["dataset", "pull", src, str(other), "--no-progress"]) != 0
    assert "holds a different dataset" in capsys.readouterr().err and _digests(other) == before
    assert main(["dataset", "pull", src, str(other), "--no-progress", "--force"]) == 0
    assert "moved the dataset that was in" in capsys.readouterr().out
    assert _digests(other) == _digests(dataset)


def test_interrupted_pull_of_another_source_is_refused(dataset, tmp_path):
    """The pull marker tells an interrupted pull of *this* manifest from one of another dataset."""
    src_a, src_b = f"file://{tmp_path / 'a'}", f"file://{tmp_path / 'b'}"
    hub.push(dataset, src_a, progress=False)
    hub.push(_make_dataset(tmp_path / "other", seed=1), src_b, progress=False)
    out = tmp_path / "out"
    hub.pull(src_a, out, progress=False)
    (out / hub.MANIFEST).unlink()  # as an interrupted pull leaves it: no manifest yet ...
    hub.write_pull_marker(out, src_a, (tmp_path / "a" / hub.MANIFEST).read_bytes())  # ... and the marker
    with pytest.raises(DatasetError, match="holds a different dataset"):
        hub.pull(src_b, out, progress=False)
    got = hub.pull(src_a, out, progress=False)  # the same source resumes and completes
    assert _digests(out) == _digests(dataset) and not (out / hub.PULL_MARKER).exists()
    assert got["files"] == 0 and got["skipped"] == len(_digests(dataset))  # all verified in place


def test_pull_into_a_file_is_refused(dataset, tmp_path):
    src = f"file://{tmp_path / 'a'}"
    hub.push(dataset, src, progress=False)
    (tmp_path / "f").write_text("x")
    with pytest.raises(DatasetError, match="it is a file, not a folder"):
        hub.pull(src, tmp_path / "f", progress=False)


def test_file_url_round_trip(dataset, tmp_path):
    dest = f"file://{tmp_path / 'store' / 'ds'}"
    hub.push(dataset, dest, progress=False)
    assert (tmp_path / "store" / "ds" / hub.MANIFEST).is_file()
    hub.pull(dest, tmp_path / "back", progress=False)
    assert _digests(tmp_path / "back") == _digests(dataset)


def test_push_refuses_a_folder_that_is_not_a_dataset(tmp_path):
    with pytest.raises(DatasetError, match=r"is not a LeRobot dataset: meta/info.json is missing"):
        hub.push(tmp_path, f"file://{tmp_path / 'x'}", progress=False)


# -- Hub: argument handling only (no Hub server on loopback here) -----------------------------


def test_locations_are_told_apart():
    assert hub.hub_repo_id("alice/mops") == "alice/mops"
    assert hub.hub_repo_id("hf://datasets/alice/mops") == "alice/mops"
    assert hub.hub_repo_id("s3://bucket/alice/mops") is None
    with pytest.raises(
        MimicError, match=r"'mops' is neither a Hub dataset repo id \(user/name\) nor an fsspec URL"
    ):
        hub.hub_repo_id("mops")


def test_hub_endpoint_token_and_revision(monkeypatch, tmp_path):
    from lerobot.datasets.dataset_metadata import CODEBASE_VERSION

    monkeypatch.setenv("HF_ENDPOINT", "http://127.0.0.1:9/")
    assert hub.hub_endpoint() == "http://127.0.0.1:9"
    assert hub.hub_endpoint("http://other:1") == "http://other:1"
    monkeypatch.setenv("HF_HOME", str(tmp_path))
    monkeypatch.setenv("HF_TOKEN", "hf_from_env")
    assert hub.hub_token() == "hf_from_env" and hub.hub_token("hf_explicit") == "hf_explicit"
    assert hub.default_revision() == CODEBASE_VERSION
    fs, base = hub.hub_fs("alice/mops", hub.default_revision(), None, None)
    assert base == f"datasets/alice/mops@{CODEBASE_VERSION}" and fs.endpoint == "http://127.0.0.1:9"
    assert hub.hub_fs("alice/mops", "refs/pr/1", None, None)[1] == "datasets/alice/mops@refs%2Fpr%2F1"


def test_hub_offline_errors_show_endpoint_and_revision(dataset, tmp_path, monkeypatch):
    """HF_HUB_OFFLINE=1 (tests/conftest.py) stops the Hub client at its first request; the message
    it gives shows the URL it would have used: the endpoint from HF_ENDPOINT and the revision tag."""
    from lerobot.datasets.dataset_metadata import CODEBASE_VERSION

    monkeypatch.setenv("HF_ENDPOINT", "http://127.0.0.1:9")
    with pytest.raises(
        DatasetError,
        match=rf"cannot read alice/mops/mimic-manifest.json: Cannot reach "
        rf"http://127.0.0.1:9/api/datasets/alice/mops/revision/{CODEBASE_VERSION}: offline mode",
    ):
        hub.pull("alice/mops", tmp_path / "h", progress=False)
    with pytest.raises(DatasetError, match=r"revision/v2.1: offline mode"):
        hub.pull("alice/mops", tmp_path / "h", revision="v2.1", progress=False)
    with pytest.raises(MimicError, match=r"push to the Hub repo alice/mops: HF_HUB_OFFLINE is set"):
        hub.push(dataset, "alice/mops", progress=False)
    with pytest.raises(MimicError, match=r"--revision applies to Hub repos only"):
        hub.pull("s3://b/p", tmp_path, revision="v3.0")


def test_argument_parsers():
    import argparse

    p = argparse.ArgumentParser()
    hub.add_pull_arguments(p)
    a = p.parse_args(
        [
            "--endpoint-url",
            "http://h:1",
            "--storage-option",
            "anon=true",
            "--storage-option",
            "region_name=eu",
            "--revision",
            "v3.0",
            "--no-progress",
        ]
    )
    assert (a.endpoint_url, a.revision, a.progress) == ("http://h:1", "v3.0", False)
    assert hub.parse_storage_options(a.storage_option) == {"anon": True, "region_name": "eu"}
    q = argparse.ArgumentParser()
    hub.add_push_arguments(q)
    b = q.parse_args(["--private", "--branch", "dev", "--token", "hf_x"])
    assert (b.private, b.branch, b.token, b.progress) == (True, "dev", "hf_x", True)
    with pytest.raises(MimicError, match=r"--storage-option 'anon': expected KEY=VALUE"):
        hub.parse_storage_options(["anon"])


def test_killed_pull_process_resumes(dataset, s3_endpoint, tmp_path):
    """A real `kill -9` of a pulling process mid-file, then a second pull finishes the job."""
    import os
    import signal
    import subprocess
    import sys
    import time

    big = tmp_path / "big"
    shutil.copytree(dataset, big)
    (big / "meta" / "blob.bin").write_bytes(np.random.default_rng(3).bytes(32 * 2**20))  # 32 MiB
    src = f"s3://{BUCKET}/killed"
    hub.push(big, src, endpoint_url=s3_endpoint, progress=False)
    out = tmp_path / "k"
    code = f"from pathlib import Path; from mimic.data.hub import pull; pull({src!r}, Path({str(out)!r}), endpoint_url={s3_endpoint!r}, progress=False)"
    proc = subprocess.Popen([sys.executable, "-c", code], env=os.environ.copy())
    part = out / "meta" / "blob.bin.part"
    deadline = time.monotonic() + 60
    while (
        not (part.is_file() and part.stat().st_size >= 2**20)
        and time.monotonic() < deadline
        and proc.poll() is None
    ):
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the pull finished before it could be killed"
    kept = part.stat().st_size
    assert 0 < kept < 32 * 2**20
    assert not (out / hub.MANIFEST).exists() and not (out / hub.INFO).exists()  # does not look complete
    got = hub.pull(src, out, endpoint_url=s3_endpoint, progress=False)
    total = _pushed_bytes(big)
    assert 0 < got["bytes"] <= total - kept and got["skipped"] > 0
    assert _digests(out) == _digests(big)


def test_cli_push_and_pull(dataset, s3_endpoint, tmp_path, capsys):
    from mimic.cli import main

    src = f"s3://{BUCKET}/cli"
    assert main(["dataset", "push", str(dataset), src, "--endpoint-url", s3_endpoint, "--no-progress"]) == 0
    assert (
        main(["dataset", "pull", src, str(tmp_path / "c"), "--endpoint-url", s3_endpoint, "--no-progress"])
        == 0
    )
    out = capsys.readouterr().out
    n = len(_digests(dataset))
    assert (
        f"pushed {dataset} -> {src}: {n} file(s)" in out
        and f"pulled {src} -> {tmp_path / 'c'}: {n} file(s)" in out
    )
    assert _digests(tmp_path / "c") == _digests(dataset)


def test_hub_push_to_a_closed_loopback_endpoint(dataset, monkeypatch):
    """Online mode against 127.0.0.1:<closed port>: the real HTTP client fails, mimic says where."""
    from huggingface_hub import constants

    monkeypatch.setattr(constants, "HF_HUB_OFFLINE", False)
    monkeypatch.setenv("HF_TOKEN", "hf_dummy")
    url = f"http://127.0.0.1:{_free_port()}"
    with pytest.raises(
        DatasetError, match=rf"push to the Hub repo alice/mops at {url} failed: .*Connection refused"
    ):
        hub.push(dataset, "alice/mops", endpoint_url=url, progress=False)


def test_quarantined_files_are_not_pushed(dataset, tmp_path):
    """What `mimic dataset repair` moved aside stays local: it is not part of the dataset."""
    import shutil

    root = tmp_path / "ds"
    shutil.copytree(dataset, root, ignore=shutil.ignore_patterns(".mimic.lock"))
    (root / ".mimic-quarantine" / "20261212-000000").mkdir(parents=True)
    (root / ".mimic-quarantine" / "20261212-000000" / "REPAIR.txt").write_text("moved aside\n")
    dest = tmp_path / "remote"
    hub.push(root, dest.as_uri(), progress=False, command="dataset")
    manifest = json.loads((dest / hub.MANIFEST).read_text())
    assert not [f["path"] for f in manifest["files"] if ".mimic-quarantine" in f["path"]]
    assert not (dest / ".mimic-quarantine").exists()
    assert {f["path"] for f in manifest["files"]} == set(_digests(dataset))
