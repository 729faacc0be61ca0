"""The MuJoCo bodies for a 3-D replay: link geometry from the compiled model, body poses
from recorded joint positions, and a camera that frames the whole system (no rerun here).

Geometry is read from the compiled ``MjModel`` (so a variant's ``MjSpec`` edits are shown as
they are simulated): spheres, ellipsoids, capsules, cylinders and boxes, in their body's frame
(metres). Planes, height fields and meshes are left out. Poses are world-frame positions (m)
and orientations (quaternions) of every body that carries geometry, from ``mj_kinematics``
on a private ``MjData``, so the simulation's own data is never touched. ``hinge_view`` looks
along the first hinge from the side away from the fixed geometry (the pendulum from its front,
the arm from above), far enough back to hold every pose the joints' ranges allow.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

__all__ = ["BodyPoses", "Camera", "Shape", "body_shapes", "hinge_view", "reach_box"]

_KINDS = {
    mujoco.mjtGeom.mjGEOM_SPHERE: "sphere",
    mujoco.mjtGeom.mjGEOM_ELLIPSOID: "ellipsoid",
    mujoco.mjtGeom.mjGEOM_CAPSULE: "capsule",
    mujoco.mjtGeom.mjGEOM_CYLINDER: "cylinder",
    mujoco.mjtGeom.mjGEOM_BOX: "box",
}


@dataclass(frozen=True)
class Shape:
    """One geom in its body's frame: ``pos`` (3,) m, ``quat`` (4,) as (w, x, y, z), MuJoCo
    ``size`` (3,) m (radius / half-length / half-sizes by kind), ``rgba`` (4,) in [0, 1]."""

    body: str
    name: str
    kind: str
    pos: np.ndarray
    quat: np.ndarray
    size: np.ndarray
    rgba: np.ndarray

    @property
    def fixed(self) -> bool:
        """True for geoms of the world body (they never move)."""
        return self.body == "world"


def _model(model) -> mujoco.MjModel:
    """A ``mujoco.MjModel`` from itself or a dm_control wrapper (``.ptr``)."""
    return getattr(model, "ptr", model)


def _rgba(m: mujoco.MjModel, g: int) -> np.ndarray:
    """Geom ``g``'s colour: its material's if it has one, else its own."""
    matid = m.geom_matid[g]
    return m.mat_rgba[matid] if matid >= 0 else m.geom_rgba[g]


def _drawable(m: mujoco.MjModel) -> list[int]:
    """Ids of the geoms a replay draws: the kinds in ``_KINDS``, not invisible (alpha 0)."""
    return [
        g for g in range(m.ngeom) if mujoco.mjtGeom(m.geom_type[g]) in _KINDS and _rgba(m, g)[3] > 0
    ]


def body_shapes(model) -> list[Shape]:
    """The drawable geoms of the compiled ``model`` (invisible ones, alpha 0, left out), in
    their material's colour if they have one."""
    m = _model(model)
    shapes = []
    for g in _drawable(m):
        kind = _KINDS[mujoco.mjtGeom(m.geom_type[g])]
        body = m.body(m.geom_bodyid[g]).name or f"body{m.geom_bodyid[g]}"
        shapes.append(
            Shape(
                body,
                m.geom(g).name or f"geom{g}",
                kind,
                m.geom_pos[g].copy(),
                m.geom_quat[g].copy(),
                m.geom_size[g].copy(),
                _rgba(m, g).copy(),
            )  # fmt: skip
        )
    return shapes


class BodyPoses:
    """World poses of the bodies that carry geometry, for a sequence of ``qpos``."""

    def __init__(self, model, bodies: list[str]) -> None:
        self.model = _model(model)
        self.data = mujoco.MjData(self.model)
        self.bodies = list(bodies)
        self._ids = [self.model.body(b).id for b in self.bodies]

    def __call__(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions ``(T, B, 3)`` in m and quaternions ``(T, B, 4)`` as (w, x, y, z) for
        ``qpos`` ``(T, nq)``."""
        q = np.atleast_2d(qpos)
        m, d = self.model, self.data
        pos, quat = np.empty((len(q), m.nbody, 3)), np.empty((len(q), m.nbody, 4))
        qp, xpos, xquat = d.qpos, d.xpos, d.xquat  # views, fetched once (each access allocates)
        for t in range(len(q)):
            qp[:] = q[t]
            mujoco.mj_kinematics(m, d)
            pos[t], quat[t] = xpos, xquat
        return pos[:, self._ids], quat[:, self._ids]


def _random_qpos(m: mujoco.MjModel, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` joint positions: hinges and slides uniform over their range (an unlimited
    hinge over ±π, an unlimited slide at its reference), ball and free joints at qpos0."""
    q = np.tile(m.qpos0, (count, 1))
    for j in range(m.njnt):
        kind = mujoco.mjtJoint(m.jnt_type[j])
        if kind not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
            continue
        adr = m.jnt_qposadr[j]
        if m.jnt_limited[j]:
            lo, hi = m.jnt_range[j]
        elif kind == mujoco.mjtJoint.mjJNT_HINGE:
            lo, hi = -np.pi, np.pi
        else:
            continue
        q[:, adr] = rng.uniform(lo, hi, count)
    return q


def reach_box(model, samples: int = 256) -> tuple[np.ndarray, np.ndarray]:
    """World-frame box ``(low, high)``, m, holding every drawable geom's bounding sphere over
    qpos0 and ``samples`` random joint positions within the joints' ranges (fixed seed)."""
    m = _model(model)
    d = mujoco.MjData(m)
    geoms = _drawable(m)
    q = np.vstack([m.qpos0, _random_qpos(m, samples, np.random.default_rng(0))])
    low, high = np.full(3, np.inf), np.full(3, -np.inf)
    rbound = m.geom_rbound[geoms][:, None]
    for qpos in q:
        d.qpos[:] = qpos
        mujoco.mj_kinematics(m, d)
        centres = d.geom_xpos[geoms]
        low = np.minimum(low, (centres - rbound).min(axis=0))
        high = np.maximum(high, (centres + rbound).max(axis=0))
    return low, high


@dataclass(frozen=True)
class Camera:
    """An eye at ``position`` looking at ``target`` with ``up`` upwards (world frame, m)."""

    position: np.ndarray
    target: np.ndarray
    up: np.ndarray


def hinge_view(model, fov_y: float = np.radians(55.0), margin: float = 1.1) -> Camera:
    """A camera on the first hinge's axis, on the side away from the world body's geoms,
    looking at the centre of ``reach_box`` from where the box's extent across the axis fills
    ``1/margin`` of a view of vertical field of view ``fov_y`` (rad; rerun's eye: 55°); up is
    world +z, or +y when the axis is vertical. Without a hinge it looks down world z."""
    m = _model(model)
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    hinges = np.flatnonzero(m.jnt_type == mujoco.mjtJoint.mjJNT_HINGE)
    axis = d.xaxis[hinges[0]].copy() if len(hinges) else np.array([0.0, 0.0, 1.0])
    low, high = reach_box(m)
    target = 0.5 * (low + high)
    fixed = [g for g in _drawable(m) if m.geom_bodyid[g] == 0]
    if fixed and float(np.mean((d.geom_xpos[fixed] - target) @ axis)) > 0:
        axis = -axis  # look at the moving parts from the side without the base
    up = np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    up = up - (up @ axis) * axis
    half = 0.5 * (high - low)
    radius = float(np.linalg.norm(half - (half @ np.abs(axis)) * np.abs(axis)))
    near = float(half @ np.abs(axis))  # the box's depth towards the eye
    distance = near + margin * radius / np.tan(0.5 * fov_y)
    return Camera(target + distance * axis, target, up / np.linalg.norm(up))
