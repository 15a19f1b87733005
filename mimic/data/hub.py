"""Dataset push and pull: to/from a Hugging Face Hub dataset repo or any fsspec URL, verified.

``DEST``/``SRC`` is either a Hub dataset repo id (``user/name``, or ``hf://datasets/user/name``) or
an fsspec URL (``s3://bucket/prefix``, ``file:///abs/path``, ``gcs://...``).

**Manifest.** Push writes ``mimic-manifest.json`` at the destination *after* every file: each
file's POSIX path relative to the dataset root, its size in bytes and its SHA-256. A destination
without a manifest is therefore an incomplete push (a re-push deletes the old manifest before it
uploads anything). On the Hub, the files, the manifest and LeRobot's dataset card go up in *one*
commit (atomic), which is then tagged with LeRobot's codebase version (e.g. ``v3.0``), as
``LeRobotDataset.push_to_hub`` does.

**Pull** reads the manifest first and refuses it (listing every problem) when a path is absolute,
contains ``..``/``.``/empty parts or a backslash, or would land outside the target folder through a
symlink. Each file is downloaded into ``<name>.part`` while being hashed, checked against the
manifest and renamed into place; an interrupted pull resumes: files already present with the right
hash are skipped, and a ``.part`` is continued from its length (range read) and re-fetched from
zero if the result does not verify. ``meta/info.json`` (what makes a folder a LeRobot dataset) is
moved aside while other files are fetched and written last, and the local copy of the manifest is
written only after every file verified: a partially pulled target never looks complete.

**A pull never replaces another dataset.** The target must be empty, a completed pull of the same
manifest, an interrupted pull of the same manifest (``mimic-pull.json.part`` records which one while
a pull is under way), or hold only files that already verify against the manifest. Anything else —
another dataset with the same LeRobot file names, another version of this one, a stray file — is
refused before a byte is written, naming both datasets and the files that differ. ``force=True``
(``--force``) first moves the old folder aside to ``DIR.replaced-YYYYmmdd-HHMMSS`` (never deletes).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import time
from argparse import ArgumentParser
from pathlib import Path
from typing import Any
from urllib.parse import quote, urlsplit

from tqdm import tqdm

from mimic.data.lock import DatasetLock
from mimic.data.manifest import (
    CHUNK,
    INFO,
    MANIFEST,
    MANIFEST_FORMAT,
    MANIFEST_VERSION,
    PULL_MARKER,
    FileEntry,
    build_manifest,
    hash_into,
    is_intact,
    manifest_json,
    parse_manifest,
    prepare_target,
    sha256_file,
    write_pull_marker,
)
from mimic.errors import DatasetError, MimicError, WriteFailedError, disk_full_cause

_REPO_ID = re.compile(r"^[A-Za-z0-9][\w.-]*/[\w.-]+$")
__all__ = [  # the manifest's names stay reachable here, where push/pull users look for them
    "INFO",
    "MANIFEST",
    "MANIFEST_FORMAT",
    "MANIFEST_VERSION",
    "PULL_MARKER",
    "FileEntry",
    "build_manifest",
    "manifest_json",
    "parse_manifest",
    "pull",
    "push",
    "sha256_file",
    "write_pull_marker",
]
Stats = dict[str, Any]  # {"files": fetched/sent, "bytes": transferred, "seconds": wall, "skipped": n}


# -- arguments --------------------------------------------------------------------------------


def _common_arguments(parser: ArgumentParser) -> None:
    parser.add_argument(
        "--endpoint-url",
        help="S3-compatible endpoint or Hub endpoint "
        "(default: $AWS_ENDPOINT_URL_S3 / $AWS_ENDPOINT_URL for s3://, $HF_ENDPOINT for the Hub)",
    )
    parser.add_argument(
        "--storage-option",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="extra fsspec storage option (repeatable; VALUE parsed as JSON when it can be)",
    )
    parser.add_argument(
        "--token", help="Hub token (default: $HF_TOKEN, then the token saved by `hf auth login`)"
    )
    parser.add_argument("--no-progress", dest="progress", action="store_false", help="hide progress bars")


def add_push_arguments(parser: ArgumentParser) -> None:
    """Options of ``mimic dataset push DIR DEST`` (the caller adds the positionals)."""
    _common_arguments(parser)
    parser.add_argument("--private", action="store_true", help="create the Hub repo as private")
    parser.add_argument("--branch", help="Hub branch to push to (default: main)")


def add_pull_arguments(parser: ArgumentParser) -> None:
    """Options of ``mimic dataset pull SRC DIR`` (the caller adds the positionals)."""
    _common_arguments(parser)
    parser.add_argument(
        "--revision", help="Hub revision (default: LeRobot's codebase version tag, e.g. v3.0)"
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="if DIR holds a different dataset, move it aside to DIR.replaced-<time> first (never deleted)",
    )


def parse_storage_options(items: list[str] | None) -> dict[str, Any]:
    """``["anon=true", "region_name=eu"]`` → ``{"anon": True, "region_name": "eu"}``."""
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise MimicError(f"--storage-option {item!r}: expected KEY=VALUE")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


# -- where: Hub repo or fsspec URL ------------------------------------------------------------


def hub_repo_id(location: str) -> str | None:
    """The repo id if ``location`` names a Hub dataset repo, else None (an fsspec URL)."""
    if location.startswith("hf://datasets/"):
        return location.removeprefix("hf://datasets/").strip("/")
    if "://" not in location and _REPO_ID.match(location):
        return location
    if "://" not in location:
        raise MimicError(
            f"{location!r} is neither a Hub dataset repo id (user/name) nor an fsspec URL "
            "(s3://bucket/prefix, file:///absolute/path)"
        )
    return None


def hub_endpoint(endpoint_url: str | None = None) -> str:
    """``--endpoint-url``, else ``$HF_ENDPOINT`` (read now, not at import), else huggingface.co."""
    from huggingface_hub import constants

    return (endpoint_url or os.environ.get("HF_ENDPOINT") or constants.ENDPOINT).rstrip("/")


def hub_token(token: str | None = None) -> str | None:
    """``--token``, else ``$HF_TOKEN``, else the token file written by ``hf auth login``."""
    from huggingface_hub import get_token

    return token or get_token()


def default_revision() -> str:
    """LeRobot's codebase version, the tag ``push_to_hub`` puts on each pushed revision."""
    from lerobot.datasets.dataset_metadata import CODEBASE_VERSION

    return CODEBASE_VERSION


def open_fs(url: str, endpoint_url: str | None, storage_options: dict[str, Any]) -> tuple[Any, str]:
    """(fsspec filesystem, base path) of an fsspec URL; s3 gets the endpoint and a fresh client."""
    import fsspec

    scheme = urlsplit(url).scheme
    opts = dict(storage_options)
    if scheme in ("s3", "s3a"):
        endpoint = endpoint_url or os.environ.get("AWS_ENDPOINT_URL_S3") or os.environ.get("AWS_ENDPOINT_URL")
        if endpoint:
            opts.setdefault("client_kwargs", {}).setdefault("endpoint_url", endpoint)
        opts.setdefault("skip_instance_cache", True)
    elif scheme == "file":
        opts.setdefault("auto_mkdir", True)
    elif endpoint_url:
        raise MimicError(f"--endpoint-url applies to s3:// URLs and Hub repos, not {scheme}://")
    try:
        fs, base = fsspec.core.url_to_fs(url, **opts)
    except (ImportError, ValueError, TypeError) as e:
        raise MimicError(f"cannot open {url}: {e}") from e
    return fs, base.rstrip("/")


def hub_fs(repo_id: str, revision: str, endpoint_url: str | None, token: str | None) -> tuple[Any, str]:
    """(HfFileSystem, base path) of a Hub dataset repo at ``revision``: pull reads it like any fsspec FS."""
    from huggingface_hub import HfFileSystem

    fs = HfFileSystem(endpoint=hub_endpoint(endpoint_url), token=hub_token(token), skip_instance_cache=True)
    return fs, f"datasets/{repo_id}@{quote(revision, safe='')}"


# -- manifest ---------------------------------------------------------------------------------


def push(root: Path, dest: str, **opts: Any) -> Stats:
    """Upload the dataset at ``root`` to ``dest`` and write its manifest there.

    ``opts`` are the options of :func:`add_push_arguments` by their argparse names
    (``endpoint_url``, ``storage_option``, ``token``, ``private``, ``branch``, ``progress``); other keys
    (the rest of an argparse namespace) are ignored.
    """

    root, t0 = Path(root), time.perf_counter()
    repo_id = hub_repo_id(dest)
    if not (root / INFO).is_file():
        raise DatasetError(f"{root} is not a LeRobot dataset: {INFO} is missing")
    with DatasetLock(root, "pushing"):  # no recorder may change the files while they are hashed and sent
        entries = build_manifest(root, opts.get("progress", True))
        manifest = manifest_json(entries, root)
        if repo_id is not None:
            stats = _push_hub(root, repo_id, entries, manifest, opts)
        else:
            fs, base = open_fs(
                dest, opts.get("endpoint_url"), parse_storage_options(opts.get("storage_option"))
            )
            stats = _push_fs(root, fs, base, dest, entries, manifest, opts.get("progress", True))
    return {**stats, "seconds": time.perf_counter() - t0}


def _remote_manifest(fs: Any, base: str) -> dict[str, str]:
    """path → sha256 of a previous push at ``base`` (empty when none or unreadable)."""
    try:
        doc = json.loads(fs.cat_file(f"{base}/{MANIFEST}"))
        return {f["path"]: f["sha256"] for f in doc["files"]}
    except (OSError, ValueError, KeyError, TypeError):
        return {}


def _push_fs(
    root: Path, fs: Any, base: str, dest: str, entries: list[FileEntry], manifest: bytes, progress: bool
) -> Stats:
    previous = _remote_manifest(fs, base)
    try:
        if fs.exists(f"{base}/{MANIFEST}"):
            fs.rm_file(f"{base}/{MANIFEST}")  # until the new one is written, the destination is incomplete
        todo = [
            e
            for e in entries
            if not (previous.get(e.path) == e.sha256 and _remote_size(fs, base, e) == e.size)
        ]
        with tqdm(
            total=sum(e.size for e in todo), unit="B", unit_scale=True, desc="push", disable=not progress
        ) as bar:
            for e in todo:
                with open(root / e.path, "rb") as src, fs.open(f"{base}/{e.path}", "wb") as dst:
                    while chunk := src.read(CHUNK):
                        dst.write(chunk)
                        bar.update(len(chunk))
        fs.pipe_file(f"{base}/{MANIFEST}", manifest)
    except OSError as e:
        raise DatasetError(f"push to {dest} failed: {e}") from e
    return {"files": len(todo), "bytes": sum(e.size for e in todo), "skipped": len(entries) - len(todo)}


def _remote_size(fs: Any, base: str, e: FileEntry) -> int | None:
    try:
        return int(fs.size(f"{base}/{e.path}"))
    except (OSError, ValueError):
        return None


def _push_hub(
    root: Path, repo_id: str, entries: list[FileEntry], manifest: bytes, opts: dict[str, Any]
) -> Stats:
    """One atomic commit (files + manifest + LeRobot card), then the codebase-version tag."""
    import httpx
    from huggingface_hub import CommitOperationAdd, HfApi
    from huggingface_hub.errors import HfHubHTTPError, OfflineModeIsEnabled, RevisionNotFoundError
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata
    from lerobot.datasets.utils import create_lerobot_dataset_card

    endpoint, tag, branch = hub_endpoint(opts.get("endpoint_url")), default_revision(), opts.get("branch")
    api = HfApi(endpoint=endpoint, token=hub_token(opts.get("token")))
    info = LeRobotDatasetMetadata(repo_id, root=root).info
    card = create_lerobot_dataset_card(dataset_info=info, license="apache-2.0", repo_id=repo_id)
    ops = [CommitOperationAdd(path_in_repo=e.path, path_or_fileobj=str(root / e.path)) for e in entries]
    ops += [CommitOperationAdd(MANIFEST, manifest), CommitOperationAdd("README.md", str(card).encode())]
    try:
        api.create_repo(repo_id, repo_type="dataset", private=opts.get("private") or None, exist_ok=True)
        if branch:
            api.create_branch(repo_id, branch=branch, repo_type="dataset", exist_ok=True)
        api.create_commit(
            repo_id,
            ops,
            commit_message=f"mimic dataset push ({len(entries)} files)",
            repo_type="dataset",
            revision=branch,
        )
        with contextlib.suppress(RevisionNotFoundError):
            api.delete_tag(repo_id, tag=tag, repo_type="dataset")
        api.create_tag(repo_id, tag=tag, revision=branch, repo_type="dataset")
    except OfflineModeIsEnabled as e:
        raise MimicError(f"push to the Hub repo {repo_id}: HF_HUB_OFFLINE is set ({e})") from e
    except (HfHubHTTPError, httpx.HTTPError, OSError) as e:
        raise DatasetError(f"push to the Hub repo {repo_id} at {endpoint} failed: {e}") from e
    return {"files": len(entries), "bytes": sum(e.size for e in entries), "skipped": 0}


# -- pull -------------------------------------------------------------------------------------


def pull(src: str, root: Path, **opts: Any) -> Stats:
    """Download the dataset at ``src`` into ``root``, verifying every file against its manifest.

    ``opts``: the options of :func:`add_pull_arguments` by argparse name (``endpoint_url``,
    ``storage_option``, ``token``, ``revision``, ``progress``); other keys are ignored.
    """

    root, t0 = Path(root), time.perf_counter()
    repo_id = hub_repo_id(src)
    if repo_id is not None:
        fs, base = hub_fs(
            repo_id, opts.get("revision") or default_revision(), opts.get("endpoint_url"), opts.get("token")
        )
    elif opts.get("revision"):
        raise MimicError(f"--revision applies to Hub repos only, not to {src}")
    else:
        fs, base = open_fs(src, opts.get("endpoint_url"), parse_storage_options(opts.get("storage_option")))
    raw = _read_remote(fs, f"{base}/{MANIFEST}", src)
    entries = parse_manifest(raw, root, f"{src}/{MANIFEST}")
    moved_aside = prepare_target(root, entries, raw, src, force=bool(opts.get("force")))
    root.mkdir(parents=True, exist_ok=True)
    with DatasetLock(root, "pulling"):  # one pull (or recorder) at a time in this folder
        write_pull_marker(root, src, raw)
        stats = _pull_files(fs, base, src, root, entries, raw, opts.get("progress", True))
        (root / PULL_MARKER).unlink(missing_ok=True)
    return {**stats, "seconds": time.perf_counter() - t0, "moved_aside": moved_aside}


def _transport_errors() -> tuple[type[BaseException], ...]:
    """What a filesystem may raise for a failed transfer: OSError, and httpx's errors (the Hub)."""
    try:
        import httpx
    except ImportError:
        return (OSError,)
    return (OSError, httpx.HTTPError)


def _read_remote(fs: Any, path: str, src: str) -> bytes:
    try:
        return fs.cat_file(path)
    except FileNotFoundError as e:
        raise DatasetError(
            f"{src} has no {MANIFEST}: it was not pushed by `mimic dataset push`, or the push did not finish"
        ) from e
    except _transport_errors() as e:
        raise DatasetError(f"cannot read {src}/{MANIFEST}: {e}") from e


def _pull_files(
    fs: Any, base: str, src: str, root: Path, entries: list[FileEntry], manifest: bytes, progress: bool
) -> Stats:
    done = [e for e in entries if is_intact(root / e.path, e)]
    todo = [e for e in entries if e not in done]
    if todo:  # from here until the end the target must not look complete
        (root / MANIFEST).unlink(missing_ok=True)
        info = root / INFO
        if info.is_file():
            os.replace(info, info.with_name(info.name + ".part"))
            if not any(e.path == INFO for e in todo):
                todo.append(next(e for e in entries if e.path == INFO))
        todo.sort(key=lambda e: e.path == INFO)  # meta/info.json last
    fetched = 0
    with tqdm(
        total=sum(e.size for e in todo), unit="B", unit_scale=True, desc="pull", disable=not progress
    ) as bar:
        for e in todo:
            fetched += _fetch(fs, f"{base}/{e.path}", f"{src}/{e.path}", root / e.path, e, bar)
    root.mkdir(parents=True, exist_ok=True)
    tmp = root / (MANIFEST + ".part")
    tmp.write_bytes(manifest)  # the local copy says: this pull is complete
    os.replace(tmp, root / MANIFEST)
    return {"files": len(todo), "bytes": fetched, "skipped": len(entries) - len(todo)}


def _fetch(fs: Any, remote: str, shown: str, dest: Path, e: FileEntry, bar: tqdm, resume: bool = True) -> int:
    """Fetch ``remote`` into ``dest.part`` (continuing it when ``resume``), verify, rename; bytes fetched."""
    part = dest.with_name(dest.name + ".part")
    dest.parent.mkdir(parents=True, exist_ok=True)
    h, offset = hashlib.sha256(), 0
    if resume and part.is_file() and part.stat().st_size <= e.size:
        offset = part.stat().st_size
        hash_into(h, part)
    elif part.exists():
        part.unlink()
    bar.update(offset)
    try:
        fetched = _append_remote(fs, remote, part, offset, h, bar) if offset < e.size or e.size == 0 else 0
    except FileNotFoundError as err:
        raise DatasetError(f"{shown} is listed in the manifest but missing at the source") from err
    except _transport_errors() as err:
        full = disk_full_cause(err)
        if full is not None:  # the local copy could not grow: name it, not the source
            raise WriteFailedError(part, f"{full.strerror} (downloading {shown})") from err
        raise DatasetError(f"cannot download {shown}: {err}") from err
    size = offset + fetched
    if (size, h.hexdigest()) != (e.size, e.sha256):
        if offset:  # the kept .part may be the culprit: fetch the whole file once more
            bar.update(-size)
            part.unlink()
            return fetched + _fetch(fs, remote, shown, dest, e, bar, resume=False)
        part.unlink()
        raise DatasetError(
            f"checksum mismatch for {shown}: the manifest says {e.size} bytes, sha256 {e.sha256}; "
            f"downloaded {size} bytes, sha256 {h.hexdigest()}"
        )
    os.replace(part, dest)
    return fetched


def _append_remote(fs: Any, remote: str, part: Path, offset: int, h: Any, bar: tqdm) -> int:
    """Append ``remote[offset:]`` to ``part`` (range read), hashing into ``h``; bytes read."""
    fetched = 0
    with fs.open(remote, "rb") as f, open(part, "ab" if offset else "wb") as out:
        if offset:
            f.seek(offset)
        while chunk := f.read(CHUNK):
            out.write(chunk)
            h.update(chunk)
            fetched += len(chunk)
            bar.update(len(chunk))
        out.flush()
        os.fsync(out.fileno())
    return fetched
