"""The MuJoCo bodies for a 3-D replay: link geometry from the compiled model, body poses
from recorded joint positions, and a camera that frames the whole system (no rerun here).

Geometry is read from the compiled ``MjModel`` (so a variant's ``MjSpec`` edits are shown as
they are simulated): spheres, ellipsoids, capsules, cylinders and boxes, in their body's frame
(metres). Planes, height fields and meshes are left out. Poses are world-frame positions (m)
and orientations (quaternions) of every body that carries geometry, from ``mj_kinematics``
on a private ``MjData``, so the simulation's own data is never touched. ``system_view`` looks
the way the model's camera does (the pendulum along its hinge, the arm from above), far
enough back to hold every pose the joints' ranges allow.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

__all__ = ["BodyPoses", "Camera", "Shape", "body_shapes", "reach_box", "system_view"]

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
    """World-frame box ``(low, high)``, m, holding every drawable geom's bounding box over
    qpos0 and ``samples`` random joint positions within the joints' ranges (fixed seed)."""
    m = _model(model)
    d = mujoco.MjData(m)
    geoms = _drawable(m)
    centre, half = m.geom_aabb[geoms, :3], m.geom_aabb[geoms, 3:]  # in each geom's frame
    q = np.vstack([m.qpos0, _random_qpos(m, samples, np.random.default_rng(0))])
    low, high = np.full(3, np.inf), np.full(3, -np.inf)
    for qpos in q:
        d.qpos[:] = qpos
        mujoco.mj_kinematics(m, d)
        R = d.geom_xmat[geoms].reshape(-1, 3, 3)
        mid = d.geom_xpos[geoms] + np.einsum("gij,gj->gi", R, centre)
        reach = np.einsum("gij,gj->gi", np.abs(R), half)
        low = np.minimum(low, (mid - reach).min(axis=0))
        high = np.maximum(high, (mid + reach).max(axis=0))
    return low, high


@dataclass(frozen=True)
class Camera:
    """An eye at ``position`` looking at ``target`` with ``up`` upwards (world frame, m)."""

    position: np.ndarray
    target: np.ndarray
    up: np.ndarray


def _view_direction(m: mujoco.MjModel, d: mujoco.MjData, target: np.ndarray):
    """(direction the eye looks in, up): the model's first camera's if it has one, else
    along the first hinge from the side away from the world body's geoms, up world +z (or
    +y when that axis is vertical)."""
    if m.ncam:
        xmat = d.cam_xmat[0].reshape(3, 3)  # columns: the camera's right, up and back
        return -xmat[:, 2].copy(), xmat[:, 1].copy()
    hinges = np.flatnonzero(m.jnt_type == mujoco.mjtJoint.mjJNT_HINGE)
    axis = d.xaxis[hinges[0]].copy() if len(hinges) else np.array([0.0, 0.0, 1.0])
    fixed = [g for g in _drawable(m) if m.geom_bodyid[g] == 0]
    if fixed and float(np.mean((d.geom_xpos[fixed] - target) @ axis)) > 0:
        axis = -axis  # look at the moving parts from the side without the base
    up = np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    return -axis, up


def system_view(model, fov_y: float = np.radians(55.0), margin: float = 1.1) -> Camera:
    """A camera that frames the whole system: looking at the centre of ``reach_box`` in the
    direction of the model's first camera (the pendulum's "front", along its hinge; the
    arm's "top"), else along the first hinge, from where the box's extent across the view
    fills ``1/margin`` of a vertical field of view ``fov_y`` (rad; rerun's eye: 55°, which a
    blueprint cannot change, so the model camera's own position and field of view are not
    used)."""
    m = _model(model)
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    mujoco.mj_camlight(m, d)
    low, high = reach_box(m)
    target = 0.5 * (low + high)
    forward, up = _view_direction(m, d, target)
    forward /= np.linalg.norm(forward)
    up = up - (up @ forward) * forward
    corners = target + 0.5 * (high - low) * np.array(np.meshgrid(*[[-1, 1]] * 3)).reshape(3, -1).T
    offsets = corners - target
    along = offsets @ forward
    radius = float(np.linalg.norm(offsets - along[:, None] * forward, axis=1).max())
    distance = float(-along.min()) + margin * radius / np.tan(0.5 * fov_y)
    return Camera(target - distance * forward, target, up / np.linalg.norm(up))
