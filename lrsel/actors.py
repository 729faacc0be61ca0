"""The actor side of VAC and NAC: the angle test, the Fisher-matrix estimate, the actor step
and the gradient log (thesis 2-2-3, Algorithms 2.1 and 4.1, eqs 4-5 to 4-9, 4-17).

* :func:`angle_deg` and :class:`AngleTest`: the critic counts as converged when the angle
  between two consecutive natural-gradient estimates is at most ε_angle (Algorithm 4.1 line
  12, read as ∠(w_{k+1}, w_k), the two newest solutions, since line 14 uses w_{k+1}). A zero
  or non-finite vector fails the test (e.g. w = 0 before the first step).
* :class:`FisherEstimate`: F ≈ Φ/N with Φ ← Φ + φ_a φ_aᵀ/σ² and N ← N + 1 after each action
  (4-5 to 4-7), and Φ ← η_F Φ, N ← η_F N after each actor update (4-8). For m action
  components with independent noise (our extension, section 8-1 asks for one) the Fisher
  matrix of the policy of :class:`lrsel.policies.GaussianPolicy` is
  blockdiag_j(E[φφᵀ]/σ_j²): the off-diagonal blocks are zero because
  E[(a_i − μ_i)(a_j − μ_j)] = 0 for i ≠ j. The blocks differ only by the factor 1/σ_j², so
  one n × n sum Σ φφᵀ serves all of them and F·w costs m products with it.
* :func:`actor_step`: the vanilla step α_a F w (4-9), the natural step α_a w (2-55) or the
  normalised natural step α_a w/‖w‖ (4-17).
* :class:`GradientLog`: every gradient estimate at which the angle test passed (with or
  without an actor update) and the end-of-trial estimate of every trial.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from lrsel import kernels, kernels_ac
from lrsel.checks import as_int, as_per_dim, as_positive, as_unit

__all__ = ["AngleTest", "FisherEstimate", "GradientLog", "actor_step", "angle_deg"]

Step = Literal["vanilla", "natural", "normalised"]


def norm(u: np.ndarray) -> float:
    """‖u‖ of a 1-D float array: ``np.linalg.norm``'s own formula, √(u·u) (one ``dot`` and
    a correctly rounded square root, so the same bits), without its per-call overhead."""
    return math.sqrt(float(u.dot(u)))


def angle_deg(u: np.ndarray, v: np.ndarray) -> float:
    """∠(u, v) = arccos(uᵀv / (‖u‖ ‖v‖)) in degrees; ``inf`` if either is zero or not
    finite (the angle is undefined, so no test passes on it)."""
    u, v = np.asarray(u, dtype=float), np.asarray(v, dtype=float)
    return _angle_deg(u, v, norm(u), norm(v))


def _angle_deg(u: np.ndarray, v: np.ndarray, nu: float, nv: float) -> float:
    """:func:`angle_deg` given ‖u‖ and ‖v‖."""
    if not (nu > 0.0 and nv > 0.0 and math.isfinite(nu) and math.isfinite(nv)):
        return math.inf
    c = float(u @ v) / (nu * nv)
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


class AngleTest:
    """Passes when the newest estimate is within ``eps_deg`` degrees of the previous one."""

    _previous_norm: float | None = None  # None: not known, computed (agents saved before it)

    def __init__(self, eps_deg: float, n: int) -> None:
        self.eps_deg = as_positive(eps_deg, "eps_deg", allow_zero=True)
        self.previous = np.zeros(as_int(n, "n", minimum=1))
        self._previous_norm: float | None = 0.0  # ‖previous‖ when known
        self.last_angle = math.inf

    def passed(self, w: np.ndarray) -> bool:
        """Compare ``w`` with the estimate given last time, then remember ``w`` (and ‖w‖,
        the next test's ‖previous‖)."""
        nw = norm(w)
        nv = norm(self.previous) if self._previous_norm is None else self._previous_norm
        self.last_angle = _angle_deg(w, self.previous, nw, nv)
        self.previous[:] = w
        self._previous_norm = nw
        return self.last_angle <= self.eps_deg

    def restart(self, w: np.ndarray) -> None:
        """Make ``w`` the reference of the next test (after the critic was re-solved)."""
        self.previous[:] = w
        self._previous_norm = None


class FisherEstimate:
    """F = Φ/N of a linear Gaussian policy with ``action_dim`` components (module docstring).

    Parameters
    ----------
    n_features:
        n, the length of φ_a.
    sigma:
        σ per action component (scalar broadcasts), action units.
    eta:
        η_F ∈ [0, 1], the forgetting factor applied by :meth:`forget`.
    """

    _outer: np.ndarray | None = None  # the NumPy path's φφᵀ buffer, made on first use

    def __init__(self, n_features: int, sigma: np.ndarray | float, eta: float) -> None:
        self.n = as_int(n_features, "n_features", minimum=1)
        self.sigma = np.atleast_1d(np.asarray(sigma, dtype=float))
        self.inv_var = 1.0 / as_per_dim(self.sigma, self.sigma.size, "sigma") ** 2
        self.eta = as_unit(eta, "eta")
        self.S = np.zeros((self.n, self.n))  # Σ φφᵀ (Φ = blockdiag(S/σ_j²))
        self.N = 0.0

    def add(self, phi: np.ndarray) -> None:
        """One visited state: Φ ← Φ + φφᵀ/σ², N ← N + 1 (4-6, 4-7). ``phi`` is a float
        ``(n,)`` array (not validated: a per-step call)."""
        if kernels.ENABLED:
            kernels_ac.add_outer(self.S, phi, phi)
        else:
            if self._outer is None:
                self._outer = np.empty_like(self.S)
            kernels_ac.add_outer_reference(self.S, phi, phi, self._outer)
        self.N += 1.0

    def forget(self) -> None:
        """After an actor update: Φ ← η_F Φ, N ← η_F N (4-8)."""
        self.S *= self.eta
        self.N *= self.eta

    def matrix(self) -> np.ndarray:
        """F = Φ/N, ``(m n, m n)`` (zeros before any sample)."""
        base = self.S / self.N if self.N > 0 else np.zeros_like(self.S)
        return np.kron(np.diag(self.inv_var), base)

    def vanilla(self, w: np.ndarray) -> np.ndarray:
        """The vanilla gradient F w ``(m n,)`` from the natural gradient w (4-4)."""
        if self.N <= 0:
            return np.zeros_like(w)
        W = np.asarray(w, dtype=float).reshape(self.inv_var.size, self.n)
        G = W @ self.S
        for j, iv in enumerate(self.inv_var.tolist()):
            G[j] *= iv / self.N  # (W S) · (1/σ_j²)/N row by row: the same divisions, products
        return G.reshape(-1)


def actor_step(kind: Step, alpha: float, w: np.ndarray, Fw: np.ndarray | None) -> np.ndarray:
    """Δϑ: α F w (``vanilla``, 4-9), α w (``natural``, 2-55) or α w/‖w‖ (``normalised``,
    4-17; zero for w = 0)."""
    if kind == "vanilla":
        return alpha * Fw
    if kind == "natural":
        return alpha * w
    if kind == "normalised":
        norm = float(np.linalg.norm(w))
        return alpha * w / norm if norm > 0 else np.zeros_like(w)
    raise ValueError(f"kind: expected vanilla, natural or normalised, got {kind!r}")


class GradientLog:
    """The gradient estimates of one repetition (option ``record_gradients``).

    ``add`` keeps one row per angle-test pass: trial, step within the trial, global step,
    whether the actor was updated, w and F·w. ``end_trial`` keeps the estimate at the end of
    each trial (rows with ``updated = -1``). :meth:`arrays` returns them as arrays.
    """

    def __init__(self) -> None:
        self.rows: list[tuple[int, int, int, int]] = []
        self.w: list[np.ndarray] = []
        self.Fw: list[np.ndarray] = []

    def add(self, trial: int, step: int, total: int, updated: int, w, Fw) -> None:
        self.rows.append((trial, step, total, updated))
        self.w.append(np.array(w, dtype=float))
        self.Fw.append(np.array(Fw, dtype=float))

    def arrays(self) -> dict[str, np.ndarray]:
        """``trial, step, global_step, updated`` ``(R,)`` ints and ``w, Fw`` ``(R, n_w)``."""
        rows = np.array(self.rows, dtype=np.int64).reshape(-1, 4)
        n = self.w[0].size if self.w else 0
        return {
            "trial": rows[:, 0],
            "step": rows[:, 1],
            "global_step": rows[:, 2],
            "updated": rows[:, 3],
            "w": np.array(self.w).reshape(-1, n),
            "Fw": np.array(self.Fw).reshape(-1, n),
        }
