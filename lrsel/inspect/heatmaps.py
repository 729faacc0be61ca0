"""Value-function and policy heat maps over a 2-D plane of the state space (no rerun here).

A ``MapPlane`` is a rectangle of two state components, sampled at pixel centres; every other
component is held at 0. The pendulum's plane is (θ, ω), its whole state space; the arm's is a
(ψ1, ψ2) slice at zero velocity (ψ̇1 = ψ̇2 = 0). Images are row-major (H, W): column j is the
x component increasing to the right, row i the y component decreasing downwards.

Maps are drawn in *scene units*: x in the x component's unit, y in a power of ten of the y
component's unit (``y_factor``) chosen to make the two ranges comparable, e.g. ω in 10 rad/s
beside θ in rad, so the map is not a sliver and the viewer's rulers read state values.
``to_scene`` maps states there, so trajectories and samples drawn with it lie on the image.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lrsel.rewards import wrap_angle
from lrsel.spec import TaskSpec

__all__ = ["MapPlane", "map_plane", "policy_map", "trajectory_strips", "value_map"]


@dataclass(frozen=True)
class MapPlane:
    """A rectangle ``[low, high]`` of state components ``dims = (x, y)``, ``width × height``
    pixels; ``fixed`` is the full state (state units) the other components are held at."""

    dims: tuple[int, int]
    low: tuple[float, float]
    high: tuple[float, float]
    fixed: np.ndarray
    width: int
    height: int
    names: tuple[str, str]
    units: tuple[str, str]
    label: str
    y_factor: float = 1.0

    @property
    def titles(self) -> tuple[str, str]:
        """Axis titles in scene units, e.g. ("theta [rad]", "omega [10 rad/s]")."""
        (x, y), (ux, uy) = self.names, self.units
        scaled = f"{self.y_factor:g} " if self.y_factor != 1.0 else ""
        return f"{x} [{ux}]", f"{y} [{scaled}{uy}]"

    def scene_box(self) -> tuple[float, float, float, float]:
        """The map's rectangle in scene units: (x_lo, y_lo, x_hi, y_hi)."""
        (x0, y0), (x1, y1) = self.low, self.high
        return x0, y0 / self.y_factor, x1, y1 / self.y_factor

    def axes(self) -> tuple[np.ndarray, np.ndarray]:
        """Pixel-centre coordinates: x ``(W,)`` ascending, y ``(H,)`` descending (rows)."""
        (x0, y0), (x1, y1) = self.low, self.high
        x = x0 + (np.arange(self.width) + 0.5) * (x1 - x0) / self.width
        y = y1 - (np.arange(self.height) + 0.5) * (y1 - y0) / self.height
        return x, y

    def states(self) -> np.ndarray:
        """All pixel-centre states ``(H·W, n)``, in image row-major order."""
        x, y = self.axes()
        S = np.tile(self.fixed, (self.height * self.width, 1))
        S[:, self.dims[0]] = np.tile(x, self.height)
        S[:, self.dims[1]] = np.repeat(y, self.width)
        return S

    def to_scene(self, states: np.ndarray) -> np.ndarray:
        """States ``(K, n)`` → scene coordinates ``(K, 2)``: (s_x, s_y / y_factor)."""
        s = np.asarray(states, dtype=float)
        return np.stack([s[:, self.dims[0]], s[:, self.dims[1]] / self.y_factor], axis=1)


def _bounds(spec: TaskSpec, domain, j: int) -> tuple[float, float]:
    """The map range of state component j: the agent's ``state_domain()`` if it has one,
    else ±π for an angle that wraps, the termination range, or the observation limit."""
    if domain is not None:
        return float(domain[0][j]), float(domain[1][j])
    if spec.periodic[j]:
        return -math.pi, math.pi
    t = spec.termination
    if t is not None and j in t.state_index:
        return float(t.low), float(t.high)
    if math.isfinite(spec.observation_limit[j]):
        return -float(spec.observation_limit[j]), float(spec.observation_limit[j])
    return -1.0, 1.0


def map_plane(spec: TaskSpec, domain=None, width: int = 64, height: int = 48):
    """The task's map plane: both components of a 2-D state, else the first two that are not
    rates (unit not ending in "/s"), the others held at 0 — for the arm (ψ1, ψ2) at zero
    velocity. ``domain`` is the agent's ``state_domain()`` (low, high), or None. ``y_factor``
    is the power of ten nearest to the ratio of the y range to the x range."""
    n = spec.state_dim
    if n == 2:
        dims = (0, 1)
    else:
        positions = [j for j in range(n) if not spec.state_units[j].endswith("/s")]
        dims = tuple((positions + [j for j in range(n) if j not in positions])[:2])
    lo, hi = zip(*(_bounds(spec, domain, j) for j in dims), strict=True)
    names = tuple(spec.state_names[j] for j in dims)
    held = [spec.state_names[j] for j in range(n) if j not in dims]
    label = f"({names[0]}, {names[1]})"
    if held:
        label += f" at {' = '.join(held)} = 0"
    ratio = (hi[1] - lo[1]) / (hi[0] - lo[0])
    y_factor = 10.0 ** round(math.log10(ratio)) if math.isfinite(ratio) and ratio > 0 else 1.0
    return MapPlane(
        dims, lo, hi, np.zeros(n), int(width), int(height), names,
        tuple(spec.state_units[j] for j in dims), label, y_factor,
    )  # fmt: skip


def _plane_axes(plane: MapPlane) -> list:
    x, y = plane.axes()
    axes: list = [float(v) for v in plane.fixed]
    axes[plane.dims[0]], axes[plane.dims[1]] = x, y
    return axes


def _on_plane(grid: np.ndarray, plane: MapPlane) -> np.ndarray:
    """A map over the full state grid of ``_plane_axes`` → ``(H, W, …)`` image rows."""
    a, b = plane.dims
    index = tuple(slice(None) if j in plane.dims else 0 for j in range(len(plane.fixed)))
    T = grid[index]  # (P_low, P_high, …) in dimension order
    return np.swapaxes(T, 0, 1) if a < b else T


def value_map(agent, plane: MapPlane) -> np.ndarray | None:
    """The agent's V on the plane's pixel centres, ``(H, W)``; None if it has no V."""
    V = agent.value_map(_plane_axes(plane))
    return None if V is None else _on_plane(np.asarray(V, dtype=float), plane)


def policy_map(agent, plane: MapPlane) -> np.ndarray | None:
    """The agent's greedy action (before exploration) on the pixel centres, ``(H, W, m)``;
    None if it has none. ``policy_map`` has no side effects, so drawing it leaves the
    learning run bit for bit unchanged."""
    A = agent.policy_map(_plane_axes(plane))
    return None if A is None else _on_plane(np.asarray(A, dtype=float), plane)


def trajectory_strips(plane: MapPlane, states: np.ndarray, periodic: np.ndarray) -> list:
    """A trajectory ``(K, n)`` as line strips in scene units, split where a periodic plane
    component wraps (a jump of more than π), so no segment crosses the map."""
    s = np.array(states, dtype=float)
    cut = np.zeros(len(s), dtype=bool)
    for j in plane.dims:
        if periodic[j]:
            s[:, j] = wrap_angle(s[:, j])
            cut[1:] |= np.abs(np.diff(s[:, j])) > math.pi
    xy = plane.to_scene(s)
    return [p for p in np.split(xy, np.flatnonzero(cut)) if len(p) > 1]
