"""The MuJoCo bodies for a 3-D replay: link geometry from the compiled model, and body poses
from recorded joint positions (no rerun here).

Geometry is read from the compiled ``MjModel`` (so a variant's ``MjSpec`` edits are shown as
they are simulated): spheres, ellipsoids, capsules, cylinders and boxes, in their body's frame
(metres). Planes, height fields and meshes are left out. Poses are world-frame positions (m)
and orientations (quaternions) of every body that carries geometry, from ``mj_kinematics``
on a private ``MjData``, so the simulation's own data is never touched.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

__all__ = ["BodyPoses", "Shape", "body_shapes"]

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


def body_shapes(model) -> list[Shape]:
    """The drawable geoms of the compiled ``model`` (invisible ones, alpha 0, left out), in
    their material's colour if they have one."""
    m = _model(model)
    shapes = []
    for g in range(m.ngeom):
        kind = _KINDS.get(mujoco.mjtGeom(m.geom_type[g]))
        matid = m.geom_matid[g]
        rgba = m.mat_rgba[matid] if matid >= 0 else m.geom_rgba[g]
        if kind is None or rgba[3] <= 0:
            continue
        body = m.body(m.geom_bodyid[g]).name or f"body{m.geom_bodyid[g]}"
        shapes.append(
            Shape(
                body,
                m.geom(g).name or f"geom{g}",
                kind,
                m.geom_pos[g].copy(),
                m.geom_quat[g].copy(),
                m.geom_size[g].copy(),
                rgba.copy(),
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
