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
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any
from urllib.parse import quote, urlsplit

from tqdm import tqdm

from mimic.data.lock import LOCK_NAME, DatasetLock
from mimic.errors import DatasetError, MimicError, ValidationError

MANIFEST = "mimic-manifest.json"
MANIFEST_FORMAT = "mimic-manifest"
MANIFEST_VERSION = 1
INFO = "meta/info.json"
CHUNK = 1 << 20  # bytes read/written per step
SKIP_DIRS = (
    "images",  # LeRobot's PNG staging folder (push_to_hub skips it as well)
    ".mimic-quarantine",  # what `mimic dataset repair` moved aside: local evidence, not the dataset
)
SKIP_SUFFIXES = (".part", ".tmp", ".lock")
PULL_MARKER = "mimic-pull.json.part"  # in the target while a pull is under way: source + manifest hash
_REPO_ID = re.compile(r"^[A-Za-z0-9][\w.-]*/[\w.-]+$")
_SHA256 = re.compile(r"^[0-9a-f]{64}$")
Stats = dict[str, Any]  # {"files": fetched/sent, "bytes": transferred, "seconds": wall, "skipped": n}


@dataclass(frozen=True)
class FileEntry:
    """One manifest line: ``path`` relative to the dataset root (POSIX), ``size`` in bytes."""

    path: str
    size: int
    sha256: str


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


def _hash_into(h: Any, path: Path, bar: tqdm | None = None) -> Any:
    """Feed the bytes of ``path`` into the hash object ``h`` (chunked); returns ``h``."""
    with open(path, "rb") as f:
        while chunk := f.read(CHUNK):
            h.update(chunk)
            if bar is not None:
                bar.update(len(chunk))
    return h


def sha256_file(path: Path, bar: tqdm | None = None) -> str:
    """Hex SHA-256 of the file at ``path``."""
    return _hash_into(hashlib.sha256(), path, bar).hexdigest()


def _pushed_files(root: Path) -> list[Path]:
    files = []
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root)
        if (
            not p.is_file()
            or rel.parts[0] in SKIP_DIRS
            or p.name.endswith(SKIP_SUFFIXES)
            or str(rel) == MANIFEST
        ):
            continue
        files.append(p)
    return files


def build_manifest(root: Path, progress: bool = True) -> list[FileEntry]:
    """Every file of the dataset at ``root`` (except staging/temporary files) with size and SHA-256."""
    files = _pushed_files(root)
    total = sum(p.stat().st_size for p in files)
    with tqdm(total=total, unit="B", unit_scale=True, desc="hash", disable=not progress) as bar:
        return [
            FileEntry(p.relative_to(root).as_posix(), p.stat().st_size, sha256_file(p, bar)) for p in files
        ]


def manifest_json(entries: list[FileEntry], root: Path) -> bytes:
    info = json.loads((root / INFO).read_text())
    doc = {
        "format": MANIFEST_FORMAT,
        "version": MANIFEST_VERSION,
        "codebase_version": info.get("codebase_version"),
        "total_bytes": sum(e.size for e in entries),
        "files": [e.__dict__ for e in entries],
    }
    return (json.dumps(doc, indent=1) + "\n").encode()


def _path_problems(path: object, root: Path) -> list[str]:
    if not isinstance(path, str) or not path:
        return [f"path {path!r} is not a non-empty string"]
    pure = PurePosixPath(path)
    if "\\" in path or pure.is_absolute() or re.match(r"^[A-Za-z]:", path):
        return [f"path {path!r} is absolute or not a POSIX relative path"]
    if any(part in ("", ".", "..") for part in path.split("/")):
        return [f"path {path!r} contains '..', '.' or an empty part"]
    if path == MANIFEST or path.endswith(".part"):
        return [f"path {path!r} is reserved"]
    root_r = root.resolve()
    node = root
    for part in pure.parts:
        node = node / part
        if node.is_symlink():
            return [f"path {path!r} goes through the symlink {node}"]
    if not (root / path).resolve().is_relative_to(root_r):
        return [f"path {path!r} lands outside {root}"]
    return []


def parse_manifest(raw: bytes, root: Path, where: str) -> list[FileEntry]:
    """Validate a manifest against the target ``root``; every problem is reported at once."""
    try:
        doc = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise DatasetError(f"{where}: not valid JSON: {e}") from e
    if (
        not isinstance(doc, dict)
        or doc.get("format") != MANIFEST_FORMAT
        or not isinstance(doc.get("files"), list)
    ):
        raise DatasetError(
            f"{where}: not a mimic manifest (expected format {MANIFEST_FORMAT!r} and a 'files' list)"
        )
    if doc.get("version") != MANIFEST_VERSION:
        raise DatasetError(
            f"{where}: manifest version {doc.get('version')!r}; this mimic reads {MANIFEST_VERSION}"
        )
    problems, entries, seen = [], [], set()
    for i, item in enumerate(doc["files"]):
        if not isinstance(item, dict):
            problems.append(f"files[{i}] is not an object")
            continue
        path, size, sha = item.get("path"), item.get("size"), item.get("sha256")
        errs = _path_problems(path, root)
        if not isinstance(size, int) or isinstance(size, bool) or size < 0:
            errs.append(f"files[{i}] ({path!r}): size {size!r} is not a byte count >= 0")
        if not isinstance(sha, str) or not _SHA256.match(sha):
            errs.append(f"files[{i}] ({path!r}): sha256 {sha!r} is not 64 lower-case hex digits")
        if path in seen:
            errs.append(f"path {path!r} is listed twice")
        seen.add(path)
        problems += errs
        # no problems means the checks above held; the isinstance tests restate them for the types
        if not errs and isinstance(path, str) and isinstance(size, int) and isinstance(sha, str):
            entries.append(FileEntry(path, size, sha))
    if INFO not in seen:
        problems.append(f"the manifest lists no {INFO}: what it describes is not a LeRobot dataset")
    if problems:
        raise ValidationError(f"{where}: refused", problems)
    return entries


# -- push -------------------------------------------------------------------------------------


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
    moved_aside = _prepare_target(root, entries, raw, src, force=bool(opts.get("force")))
    root.mkdir(parents=True, exist_ok=True)
    with DatasetLock(root, "pulling"):  # one pull (or recorder) at a time in this folder
        _write_marker(root, src, raw)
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


def _manifest_digest(raw: bytes) -> str:
    return hashlib.sha256(raw).hexdigest()


def _write_marker(root: Path, src: str, raw: bytes) -> None:
    """Record which manifest this folder is being pulled from, so a resumed pull recognises it."""
    tmp = root / (PULL_MARKER + ".tmp")
    tmp.write_text(json.dumps({"source": src, "manifest_sha256": _manifest_digest(raw)}))
    os.replace(tmp, root / PULL_MARKER)


def _marker_digest(root: Path) -> str | None:
    try:
        doc = json.loads((root / PULL_MARKER).read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return doc.get("manifest_sha256") if isinstance(doc, dict) else None


def _prepare_target(root: Path, entries: list[FileEntry], raw: bytes, src: str, force: bool) -> str | None:
    """Refuse (or with ``force`` move aside) a target that holds anything but this dataset.

    Returns where the old folder was moved, or ``None``. Nothing in ``root`` is written or
    removed when the pull is refused.
    """
    if not root.exists():
        return None
    if not root.is_dir():
        raise DatasetError(f"cannot pull {src} into {root}: it is a file, not a folder")
    problems = _target_problems(root, entries, raw)
    if not problems:
        return None
    if force:
        return str(_move_aside(root))
    raise DatasetError(
        f"cannot pull {src} into {root}: {root} holds a different dataset ({_describe_local(root)}); "
        f"{'; '.join(problems)}. Nothing was changed. Pull into an empty folder, or pass --force to "
        f"move {root} aside to {root.name}.replaced-<time> first"
    )


def _target_problems(root: Path, entries: list[FileEntry], raw: bytes) -> list[str]:
    """Why ``root`` is not (a complete or interrupted pull of) the manifest ``raw``; empty if it is."""

    present = [
        p.relative_to(root).as_posix()
        for p in sorted(root.rglob("*"))
        if (p.is_file() or p.is_symlink()) and p.name != LOCK_NAME
    ]
    if not present:
        return []
    digest = _manifest_digest(raw)
    local_manifest = root / MANIFEST
    if _marker_digest(root) == digest or (local_manifest.is_file() and local_manifest.read_bytes() == raw):
        return []  # an interrupted or completed pull of exactly this manifest: resume / re-verify
    by_path = {e.path: e for e in entries}
    foreign, differing = [], []
    for rel in present:
        if rel in (MANIFEST, PULL_MARKER):
            differing.append(rel)  # a pull of another manifest (another dataset or version)
        elif rel.endswith(".part") and rel[: -len(".part")] in by_path:
            continue  # a download in progress: continued or fetched again, always verified
        elif rel not in by_path:
            foreign.append(rel)
        elif not _is_intact(root / rel, by_path[rel]):
            differing.append(rel)
    out = []
    if differing:
        out.append(f"{len(differing)} file(s) differ from the source's manifest ({_shown(differing)})")
    if foreign:
        out.append(f"{len(foreign)} file(s) are not in the manifest ({_shown(foreign)})")
    return out


def _shown(paths: list[str], n: int = 5) -> str:
    return ", ".join(paths[:n]) + (f" and {len(paths) - n} more" if len(paths) > n else "")


def _describe_local(root: Path) -> str:
    """A short description of what ``root`` holds, for the refusal message."""
    info = root / INFO
    if not info.is_file():
        info = root / (INFO + ".part")
    try:
        doc = json.loads(info.read_text())
    except (OSError, json.JSONDecodeError):
        n = sum(1 for p in root.rglob("*") if p.is_file())
        return f"{n} file(s), no readable {INFO}"
    return (
        f"LeRobot {doc.get('codebase_version', '?')}, {doc.get('total_episodes', '?')} episode(s), "
        f"{doc.get('total_frames', '?')} frame(s), robot {doc.get('robot_type') or 'none'}"
    )


def _move_aside(root: Path) -> Path:
    """Rename ``root`` to a fresh ``<name>.replaced-<time>[-k]`` sibling while holding its lock."""

    stamp = time.strftime("%Y%m%d-%H%M%S")
    aside = root.with_name(f"{root.name}.replaced-{stamp}")
    k = 1
    while aside.exists():
        aside, k = root.with_name(f"{root.name}.replaced-{stamp}-{k}"), k + 1
    with DatasetLock(root, "moving aside before a pull"):  # refuse if a recorder is writing it
        os.replace(root, aside)
    return aside


def _pull_files(
    fs: Any, base: str, src: str, root: Path, entries: list[FileEntry], manifest: bytes, progress: bool
) -> Stats:
    done = [e for e in entries if _is_intact(root / e.path, e)]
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


def _is_intact(path: Path, e: FileEntry) -> bool:
    return path.is_file() and path.stat().st_size == e.size and sha256_file(path) == e.sha256


def _fetch(fs: Any, remote: str, shown: str, dest: Path, e: FileEntry, bar: tqdm, resume: bool = True) -> int:
    """Fetch ``remote`` into ``dest.part`` (continuing it when ``resume``), verify, rename; bytes fetched."""
    part = dest.with_name(dest.name + ".part")
    dest.parent.mkdir(parents=True, exist_ok=True)
    h, offset = hashlib.sha256(), 0
    if resume and part.is_file() and part.stat().st_size <= e.size:
        offset = part.stat().st_size
        _hash_into(h, part)
    elif part.exists():
        part.unlink()
    bar.update(offset)
    try:
        fetched = _append_remote(fs, remote, part, offset, h, bar) if offset < e.size or e.size == 0 else 0
    except FileNotFoundError as err:
        raise DatasetError(f"{shown} is listed in the manifest but missing at the source") from err
    except _transport_errors() as err:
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
