"""Log a MuJoCo robot's collision geometry to rerun once, statically, under its link entities.

Each geom of geom group 0 (the collision geometry robosuite draws in the "fast" renderer) in a
body named ``<prefix><link>`` is logged at ``<root>/<link>/geom_<id>`` with a static
``Transform3D`` (the geom pose in its body, MuJoCo ``geom_pos`` / ``geom_quat``) and a shape in the
geom frame: ``Boxes3D`` (half sizes), ``Ellipsoids3D`` (spheres), ``Capsules3D`` / ``Cylinders3D``
(MuJoCo axes along local z, half-length ``size[1]``), ``Mesh3D`` (the compiled mesh vertices, which
MuJoCo stores in the mesh frame). The link entities themselves receive the per-frame world poses
from :meth:`mimic.runlog.RunLog.transforms`, so the viewer shows the robot moving.
"""

from __future__ import annotations

from collections.abc import Collection
from typing import TYPE_CHECKING

import numpy as np
import rerun as rr

if TYPE_CHECKING:
    import mujoco  # imported at run time only after the rendering backend is set (render_env)


def _color(model: mujoco.MjModel, g: int) -> tuple[int, int, int, int]:
    """The geom's RGBA as uint8 (the model's colours, e.g. the fast renderer's Baxter red), opaque."""
    r, gr, b, _ = (np.clip(model.geom_rgba[g], 0, 1) * 255).astype(int)
    return int(r), int(gr), int(b), 255


def _shape(model: mujoco.MjModel, g: int) -> rr.AsComponents | None:
    import mujoco

    t, size = int(model.geom_type[g]), model.geom_size[g]
    color = _color(model, g)
    G = mujoco.mjtGeom
    if t == G.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], colors=[color], fill_mode="solid")
    if t == G.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=[color], fill_mode="solid")
    if t == G.mjGEOM_CAPSULE:  # rerun's capsule runs from its origin along +z for `length`
        return rr.Capsules3D(
            lengths=[2 * size[1]], radii=[size[0]], translations=[[0, 0, -size[1]]], colors=[color]
        )
    if t == G.mjGEOM_CYLINDER:
        return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=[color], fill_mode="solid")
    if t == G.mjGEOM_MESH:
        mid = int(model.geom_dataid[g])
        v0, nv = model.mesh_vertadr[mid], model.mesh_vertnum[mid]
        f0, nf = model.mesh_faceadr[mid], model.mesh_facenum[mid]
        return rr.Mesh3D(
            vertex_positions=model.mesh_vert[v0 : v0 + nv],
            triangle_indices=model.mesh_face[f0 : f0 + nf],
            albedo_factor=color,
        )
    return None  # planes, height fields, ellipsoids: not part of a robot's collision model here


def log_collision_geometry(
    rec: rr.RecordingStream,
    model: mujoco.MjModel,
    root: str,
    prefix: str,
    group: int = 0,
    bodies: Collection[str] | None = None,
) -> int:
    """Log every group-``group`` geom of bodies named ``prefix*`` statically; return how many.

    ``bodies`` (optional) restricts it further to those link names (``prefix`` removed).
    """
    count = 0
    for g in range(model.ngeom):
        body = model.body(int(model.geom_bodyid[g])).name
        if not body.startswith(prefix) or int(model.geom_group[g]) != group:
            continue
        if bodies is not None and body.removeprefix(prefix) not in bodies:
            continue
        shape = _shape(model, g)
        if shape is None:
            continue
        path = f"{root}/{body.removeprefix(prefix)}/geom_{g}"
        w, x, y, z = model.geom_quat[g]
        rec.log(
            path,
            rr.Transform3D(translation=model.geom_pos[g], quaternion=rr.Quaternion(xyzw=[x, y, z, w])),
            static=True,
        )
        rec.log(path, shape, static=True)
        count += 1
    return count
