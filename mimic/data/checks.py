"""Per-file and per-episode content checks used by :mod:`mimic.data.validate`.

* :func:`schema_problems`: the arrow type of every column of a data parquet against the
  ``info.json`` feature (dtype and shape; a ``shape = [n]`` vector is ``fixed_size_list<dtype>[n]``,
  a ``[1]`` feature a plain column);
* :func:`episode_value_problems`: one episode's values: finite floats, ``frame_index = 0..T-1``,
  ``timestamp_t - timestamp_{t-1} = 1/fps`` within ``TOLERANCE_S``, contiguous ``index``, and every
  ``action`` dimension named in ``meta["joint_limits"]`` inside ``[lower, upper]``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

TOLERANCE_S = 1e-4  # LeRobot's default tolerance_s
LIMIT_TOLERANCE = 1e-6  # beyond a joint limit still accepted (float32 rounding of a clipped value)
ARROW_DTYPES = {
    "float32": "float",
    "float64": "double",
    "int64": "int64",
    "int32": "int32",
    "bool": "bool",
    "string": "string",
}


def _arrow_type_of(ft: dict[str, Any]) -> str:
    base = ARROW_DTYPES.get(ft["dtype"], ft["dtype"])
    shape = list(ft["shape"])
    if shape == [1]:
        return base
    out = base
    for n in reversed(shape):
        out = f"fixed_size_list<element: {out}>[{n}]"
    return out


def _variable_list_type_of(ft: dict[str, Any]) -> str | None:
    """The variable-length list type a 1-D feature may also have: ``lerobot-edit-dataset merge``
    writes ``list<float>`` columns where the recorder wrote ``fixed_size_list<float>[n]``."""
    shape = list(ft["shape"])
    if len(shape) != 1 or shape == [1]:
        return None
    return f"list<element: {ARROW_DTYPES.get(ft['dtype'], ft['dtype'])}>"


def _describe(ft: dict[str, Any]) -> str:
    return f"{ft['dtype']}{list(ft['shape'])}"


def _describe_arrow(t: Any) -> str:
    dims = []
    while hasattr(t, "list_size"):
        dims.append(t.list_size)
        t = t.value_type
    dtype = {v: k for k, v in ARROW_DTYPES.items()}.get(str(t), str(t))
    return f"{dtype}{dims or [1]}"


def schema_problems(rel: str, schema: Any, features: dict[str, Any]) -> list[str]:
    """Columns of the data file ``rel`` that are missing, unexpected or of the wrong dtype/shape."""
    out = []
    columns = set(schema.names)
    for key, ft in features.items():
        if ft["dtype"] == "video":
            continue
        if key not in columns:
            out.append(f"{rel}: feature {key!r} of info.json has no column")
            continue
        got = schema.field(key).type
        if ft["dtype"] == "image":
            continue  # image structs are checked by LeRobotDataset when it decodes
        if str(got).replace("item:", "element:") not in (_arrow_type_of(ft), _variable_list_type_of(ft)):
            out.append(
                f"{rel}: feature {key!r} is {_describe_arrow(got)} in the file, info.json says {_describe(ft)}"
            )
    extra = sorted(columns - set(features))
    if extra:
        out.append(f"{rel}: column(s) {', '.join(map(repr, extra))} not declared in info.json features")
    return out


def _matrix(table: Any, key: str) -> np.ndarray:
    col = table.column(key).combine_chunks()
    if hasattr(col.type, "list_size"):
        n = col.type.list_size
        return np.asarray(col.flatten().to_numpy(zero_copy_only=False), dtype=np.float64).reshape(-1, n)
    if hasattr(col.type, "value_type"):  # a variable-length list column (what a stock merge writes)
        return np.asarray(col.flatten().to_numpy(zero_copy_only=False), dtype=np.float64).reshape(
            len(col), -1
        )
    return np.asarray(col.to_numpy(zero_copy_only=False), dtype=np.float64).reshape(-1, 1)


def _dim_name(names: list[str] | None, j: int) -> str:
    return repr(names[j]) if names and j < len(names) else f"#{j}"


def finite_problems(index: int, table: Any, features: dict[str, Any], names: dict[str, Any]) -> list[str]:
    out = []
    for key, ft in features.items():
        if not ft["dtype"].startswith("float"):
            continue
        x = _matrix(table, key)
        bad = ~np.isfinite(x)
        if bad.any():
            t, j = np.argwhere(bad)[0]
            out.append(
                f"episode {index}: {key!r} has {int(bad.sum())} non-finite value(s) "
                f"(first at frame {t}, dimension {_dim_name(names.get(key), j)}: {x[t, j]})"
            )
    return out


def timing_problems(index: int, table: Any, fps: float) -> list[str]:
    out = []
    frame = table.column("frame_index").to_numpy()
    if not np.array_equal(frame, np.arange(len(frame))):
        t = int(np.flatnonzero(frame != np.arange(len(frame)))[0])
        out.append(f"episode {index}: frame_index is {frame[t]} at row {t}, expected {t}")
    ts = np.asarray(table.column("timestamp").to_numpy(), dtype=np.float64)
    steps = np.diff(ts)
    back = np.flatnonzero(steps <= 0)
    if len(back):
        t = int(back[0]) + 1
        out.append(
            f"episode {index}: timestamps are not increasing: {len(back)} time(s), first at frame {t} ({ts[t]:.6g} s after {ts[t - 1]:.6g} s)"
        )
    off = np.flatnonzero((np.abs(steps - 1.0 / fps) > TOLERANCE_S) & (steps > 0))
    if len(off):
        t = int(off[0]) + 1
        out.append(
            f"episode {index}: {len(off)} timestamp step(s) differ from 1/fps = {1.0 / fps:.6g} s by more than "
            f"{TOLERANCE_S:g} s, first at frame {t} (step {steps[t - 1]:.6g} s)"
        )
    if len(ts) and abs(ts[0]) > TOLERANCE_S:
        out.append(f"episode {index}: first timestamp is {ts[0]:.6g} s, expected 0")
    g = table.column("index").to_numpy()
    if len(g) and not np.array_equal(g, np.arange(g[0], g[0] + len(g))):
        out.append(f"episode {index}: global index is not contiguous (starts at {g[0]}, {len(g)} frames)")
    return out


def limit_problems(
    index: int, table: Any, limits: dict[str, Any], action_names: list[str] | None
) -> list[str]:
    """Actions outside ``limits`` (a ``meta["joint_limits"]`` dict), one line per episode."""
    if "action" not in table.column_names or not action_names:
        return []
    a = _matrix(table, "action")
    cols = [
        (action_names.index(n), lo, hi)
        for n, lo, hi in zip(limits["names"], limits["lower"], limits["upper"], strict=True)
        if n in action_names
    ]
    if not cols:
        return []
    j = np.array([c[0] for c in cols])
    lo = np.array([c[1] for c in cols])
    hi = np.array([c[2] for c in cols])
    below, above = a[:, j] < lo - LIMIT_TOLERANCE, a[:, j] > hi + LIMIT_TOLERANCE
    bad = below | above
    if not bad.any():
        return []
    t, c = np.argwhere(bad)[0]
    side = f"< lower {lo[c]:.6g}" if below[t, c] else f"> upper {hi[c]:.6g}"
    frames = int(bad.any(axis=1).sum())
    joints = sorted({action_names[j[k]] for k in np.flatnonzero(bad.any(axis=0))})
    return [
        f"episode {index}: 'action' outside the joint limits at {frames} frame(s) (joints {', '.join(joints)}); "
        f"first at frame {t}: {action_names[j[c]]} = {a[t, j[c]]:.6g} {side}"
    ]


def episode_value_problems(
    index: int, table: Any, info: dict[str, Any], names: dict[str, Any], limits: dict[str, Any] | None
) -> list[str]:
    """Every value problem of one episode's rows ``table``."""
    feats = {k: ft for k, ft in info["features"].items() if ft["dtype"] not in ("video", "image", "string")}
    out = finite_problems(index, table, feats, names)
    out += timing_problems(index, table, float(info["fps"]))
    if limits:
        out += limit_problems(index, table, limits, names.get("action"))
    return out
