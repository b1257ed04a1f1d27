"""The walker's visible geometry read from a compiled MJCF, as plain shapes in its body frame.

The recording (``friwalk_mj.recording``) draws these shapes; keeping the MJCF reading here keeps
rerun out of it and MuJoCo out of the recording's drawing code.
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

from friwalk_mj import model as names

# MuJoCo's viewer shows geom groups 0-2 by default; 3 and up are collision-only.
VISIBLE_GROUPS = 3

SHAPES = ("box", "cylinder", "sphere", "ellipsoid", "capsule", "mesh")


class Shape(NamedTuple):
    """One visible geom in the walker body frame.

    kind: one of :data:`SHAPES` (other geom types come as a ``box``: their bounding box);
    size: MuJoCo's geom size (box and ellipsoid half sizes, radius and half length...) [m];
    position [m] and quaternion (x, y, z, w) in the body frame; rgba in [0, 255];
    vertices (N, 3) [m] and faces (M, 3) for meshes, in the body frame; part: the moving
    :class:`Part` it belongs to ('' for the walker body itself), whose frame its pose is in.
    """

    name: str
    kind: str
    size: np.ndarray
    position: np.ndarray
    quaternion: np.ndarray
    rgba: np.ndarray
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None
    part: str = ""


class Part(NamedTuple):
    """A body of the walker that turns on a hinge drawn from a per-tick column (a rear wheel on
    its axle, a caster fork on its swivel), with every body below it that is not a part itself.

    name: the MJCF body; parent: the part it hangs from ('' for the walker body); position [m]
    and quaternion (x, y, z, w): its frame in the parent's at the hinge angle 0, the frame's
    origin on the hinge axis; axis: the hinge axis (unit) in its own frame; column: the
    ``TickRecord`` column of the hinge angle [rad].
    """

    name: str
    parent: str
    position: np.ndarray
    quaternion: np.ndarray
    axis: np.ndarray
    column: str


# The walker's moving parts (MJCF body -> the per-tick column of its hinge angle).
PARTS: dict[str, str] = {
    names.REAR_WHEEL_BODY_LEFT: "wheel_angle_left",
    names.REAR_WHEEL_BODY_RIGHT: "wheel_angle_right",
    names.CASTER_FORK_BODY_LEFT: "caster_swivel_left",
    names.CASTER_FORK_BODY_RIGHT: "caster_swivel_right",
}


class WalkerGeometry(NamedTuple):
    """The walker body's origin height at the default state [m], its handles (2, 3) [m] in its
    frame (left, right), its visible shapes and its moving parts (parents before children)."""

    z0: float
    handles: np.ndarray
    shapes: list[Shape]
    parts: tuple[Part, ...] = ()


def walker_geometry(model: mujoco.MjModel, walker_body: str = names.CHASSIS_BODY) -> WalkerGeometry:
    """The visible geoms of ``walker_body`` and its descendants at the default state ``qpos0``,
    each in the frame of the :data:`PARTS` body it moves with (a part that the model has, below
    the walker body and on a single hinge), else in the walker body's.

    Raises:
        ValueError: an unknown body, the world body, or a model without the handle sites.
    """
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, walker_body)
    if bid < 0:
        bodies = [model.body(i).name for i in range(model.nbody)]
        raise ValueError(f"unknown walker body {walker_body!r}; bodies in the model: {bodies}")
    if bid == 0:
        raise ValueError("the walker body cannot be the world body")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    p_b = data.xpos[bid].copy()
    r_b = data.xmat[bid].reshape(3, 3).copy()

    def descends(body: int) -> bool:
        while body > 0:
            if body == bid:
                return True
            body = int(model.body_parentid[body])
        return False

    # Each part's frame (world): origin on its hinge axis, the body's orientation.
    frames: dict[str, tuple[np.ndarray, np.ndarray]] = {"": (p_b, r_b)}
    part_of: dict[int, str] = {}
    for name in PARTS:
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        if body <= 0 or body == bid or not descends(body) or model.body_jntnum[body] != 1:
            continue
        joint = int(model.body_jntadr[body])
        if int(model.jnt_type[joint]) != int(mujoco.mjtJoint.mjJNT_HINGE):
            continue
        frames[name] = (data.xanchor[joint].copy(), data.xmat[body].reshape(3, 3).copy())
        part_of[body] = name

    def part_of_body(body: int) -> str:
        while body > 0 and body != bid:
            if body in part_of:
                return part_of[body]
            body = int(model.body_parentid[body])
        return ""

    def in_frame(part: str, pos: np.ndarray, mat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        origin, rot = frames[part]
        rel = rot.T @ mat.reshape(3, 3)
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, rel.ravel())
        return rot.T @ (pos - origin), np.array([quat[1], quat[2], quat[3], quat[0]])

    def in_body(pos: np.ndarray, mat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return in_frame("", pos, mat)

    parts = []
    for body, name in sorted(part_of.items()):  # body ids: parents before children
        parent = part_of_body(int(model.body_parentid[body]))
        origin, rot = frames[name]
        position, quaternion = in_frame(parent, origin, rot)
        axis = np.array(model.jnt_axis[int(model.body_jntadr[body])], dtype=float)
        parts.append(
            Part(name, parent, position, quaternion, axis / np.linalg.norm(axis), PARTS[name])
        )

    g = mujoco.mjtGeom
    kinds = {
        int(g.mjGEOM_BOX): "box",
        int(g.mjGEOM_CYLINDER): "cylinder",
        int(g.mjGEOM_SPHERE): "sphere",
        int(g.mjGEOM_ELLIPSOID): "ellipsoid",
        int(g.mjGEOM_CAPSULE): "capsule",
        int(g.mjGEOM_MESH): "mesh",
    }
    shapes: list[Shape] = []
    for i in range(model.ngeom):
        gtype = int(model.geom_type[i])
        if not descends(int(model.geom_bodyid[i])) or gtype in (g.mjGEOM_PLANE, g.mjGEOM_HFIELD):
            continue
        matid = int(model.geom_matid[i])
        rgba = model.mat_rgba[matid] if matid >= 0 else model.geom_rgba[i]
        if model.geom_group[i] >= VISIBLE_GROUPS or rgba[3] <= 0.0:
            continue
        color = np.round(255 * np.clip(rgba, 0.0, 1.0)).astype(np.uint8)
        part = part_of_body(int(model.geom_bodyid[i]))
        pos, quat = in_frame(part, data.geom_xpos[i], data.geom_xmat[i])
        rmat = frames[part][1].T @ data.geom_xmat[i].reshape(3, 3)
        size = np.array(model.geom_size[i], dtype=float)
        name = model.geom(i).name or f"{model.body(int(model.geom_bodyid[i])).name}_geom{i}"
        kind = kinds.get(gtype)
        vertices = faces = None
        if kind == "mesh":
            mesh = int(model.geom_dataid[i])
            v0, nv = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
            f0, nf = int(model.mesh_faceadr[mesh]), int(model.mesh_facenum[mesh])
            vertices = model.mesh_vert[v0 : v0 + nv] @ rmat.T + pos
            faces = np.array(model.mesh_face[f0 : f0 + nf])
        elif kind is None:  # SDF and other exotic types: their bounding box
            aabb = model.geom_aabb[i]
            kind, size, pos = "box", np.array(aabb[3:], dtype=float), pos + rmat @ aabb[:3]
        shapes.append(Shape(name, kind, size, pos, quat, color, vertices, faces, part))

    handles = np.zeros((2, 3))
    for k, site in enumerate((names.HANDLE_SITE_LEFT, names.HANDLE_SITE_RIGHT)):
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
        if sid < 0:
            raise ValueError(f"the walker model has no site {site!r} (its handle)")
        handles[k] = in_body(data.site_xpos[sid], data.site_xmat[sid])[0]
    return WalkerGeometry(z0=float(p_b[2]), handles=handles, shapes=shapes, parts=tuple(parts))
