"""VGBP action selection (thesis section 6-6, eqs. 6-26 to 6-28 and 6-39).

Both forms choose the action that maximises the right-hand side of the Bellman equation,
R(s, a, s') + γ V(s'), with s' from a locally linear process model
s' = β_s s + β_a a + β_b (eq. 6-29):

* ``first_order_action``: the thesis' form. V is linearised at the *current* state,
  V(s') ≈ V(s) + ∂V/∂s(s) β_a a (eq. 6-27), and the stationarity condition
  −∂R/∂a = γ ∂V/∂s β_a (eq. 6-28) is solved. For the quadratic reward's action penalty
  −aᵀPa this is a = ½ γ P⁻¹ β_aᵀ ∂V/∂sᵀ (eq. 6-39). The state penalty of R depends on s',
  which the thesis' R(s, a) treats as independent of a; so does this form.
* ``next_state_action``: maximises R(ŝ'(a), a) + γ V(ŝ'(a)) over the action box with the
  full reward and the critic evaluated at the predicted next state (a bounded quasi-Newton
  solve started from the first-order action and the box corners). It removes the overshoot
  of section 7-2-3 (Figure 7-5), where the value is far from linear over one step.
"""

from __future__ import annotations

import math

import numpy as np

from lrsel import kernels
from lrsel.arrays import clip
from lrsel.rewards import QuadraticReward


def first_order_action(
    dV_ds: np.ndarray, beta_a: np.ndarray, P: np.ndarray, gamma: float
) -> np.ndarray:
    """a = ½ γ P⁻¹ β_aᵀ (∂V/∂s)ᵀ (eq. 6-39), unclipped. P is the diagonal of the penalty."""
    return 0.5 * gamma * (beta_a.T @ dV_ds) / P


def clipped_first_order_action(
    dV_ds: np.ndarray,
    beta_a: np.ndarray,
    P: np.ndarray,
    gamma: float,
    low: np.ndarray,
    high: np.ndarray,
) -> np.ndarray:
    """``clip(first_order_action(...), low, high)`` (Alg. 6.1 lines 13-14), a new array;
    with the kernels the scaling and the clip are one fused loop (identical bit for bit)."""
    if not kernels.ENABLED:
        return clip(first_order_action(dV_ds, beta_a, P, gamma), low, high)
    t = beta_a.T @ dV_ds  # the same NumPy product; the elementwise rest in place
    kernels.clipped_first_order(t, 0.5 * gamma, P, low, high)
    return t


def next_state_action(
    s: np.ndarray,
    beta_s: np.ndarray,
    beta_a: np.ndarray,
    beta_b: np.ndarray,
    critic,
    reward: QuadraticReward,
    gamma: float,
    low: np.ndarray,
    high: np.ndarray,
    start: np.ndarray | None = None,
    grid_points: int = 5,
    newton_steps: int = 4,
) -> np.ndarray:
    """argmax over a ∈ [low, high] of R(ŝ', a) + γ V(ŝ'), ŝ' = β_s s + β_a a + β_b.

    ``critic`` provides ``value`` and ``gradient`` for a batch of states (and may provide
    ``batch_values`` and ``batch_gradients``, the same without argument checks, as
    :class:`lrsel.critics.Critic` does; they are used when s and the fit are finite, which
    makes every ŝ' finite). The objective is evaluated at once on a grid of
    ``grid_points`` per action dimension plus ``start`` (V need not be concave, so a local
    method alone can stop on the wrong side); then up to ``newton_steps`` clipped Newton
    steps with a finite-difference Hessian (exact for a quadratic objective) refine the
    best candidate, each kept only if it improves. A step that leaves the action where it
    is (the box's edge, or no concave model) ends the search without a new evaluation. The
    termination penalty of the reward is not part of the objective (a jump, not a slope).
    """
    base = beta_s @ s + beta_b
    Q, P = reward.Q, reward.P
    m = len(low)
    value, grad = _queries(critic, base, beta_a, start)
    wrap, beta_aT = reward.wrap, beta_a.T
    minus_2Q, plus_2P = -2.0 * Q, 2.0 * P

    # -(x²)ᵀQ - (a²)ᵀP + γV = γV - (x²ᵀQ + a²ᵀP) and (-2Q) x = -2.0 * Q * x: the same IEEE
    # operations (negation is exact), with fewer array temporaries
    def objective(A: np.ndarray) -> np.ndarray:
        X = base + A @ beta_aT
        Xw = wrap(X)
        return gamma * value(X) - ((Xw * Xw) @ Q + (A * A) @ P)

    def gradient(A: np.ndarray) -> np.ndarray:
        X = base + A @ beta_aT
        return (minus_2Q * wrap(X) + gamma * grad(X)) @ beta_a - plus_2P * A

    cands, h, probe = _search_grid(low, high, grid_points)
    if start is not None:
        cands = np.vstack([np.clip(start, low, high), cands])
    q = objective(cands)
    best = int(q.argmax())
    a, f = cands[best].copy(), q[best]
    for _ in range(newton_steps):
        dq = gradient(a + probe)
        g = dq[0]
        H = (dq[1:] - g) / h[:, None]
        H = 0.5 * (H + H.T)
        if m == 1:
            # eigvalsh of a 1×1 matrix is its entry (LAPACK dsyevd returns it as is), and
            # np.linalg.solve's 1×1 LU solve is the division g / H (tests/test_vgbp.py)
            step = -(g / H[0, 0]) if H[0, 0] < 0.0 else g * 0.0
        else:
            concave = np.all(np.linalg.eigvalsh(H) < 0)
            try:
                step = -np.linalg.solve(H, g) if concave else g * 0.0
            except np.linalg.LinAlgError:
                break
        a_new = np.clip(a + step, low, high)
        if not (a_new != a).any():
            # the same point: its objective equals f up to the rounding of a batch row
            # against a single one, so a kept step would change nothing but f, and the next
            # one would stop here; NaN steps fail the comparison below as before
            break
        f_new = objective(a_new[None])[0]
        if not f_new > f:
            break
        a, f = a_new, f_new
    return a


def _queries(critic, base: np.ndarray, beta_a: np.ndarray, start: np.ndarray | None):
    """(V, ∂V/∂s) of a batch for :func:`next_state_action`: the critic's unchecked
    ``batch_values``/``batch_gradients`` when it has them and ``base``, ``beta_a`` and
    ``start`` are finite, else its checked ``value``/``gradient`` (which raise on a
    non-finite ŝ')."""
    fast = getattr(critic, "batch_values", None), getattr(critic, "batch_gradients", None)
    total = sum(base.tolist()) + sum(beta_a.ravel().tolist())
    if start is not None:
        total += sum(np.ravel(start).tolist())
    if None not in fast and math.isfinite(total):
        return fast
    return (lambda X: np.asarray(critic.value(X))), critic.gradient


_GRIDS: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _search_grid(
    low: np.ndarray, high: np.ndarray, grid_points: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The candidate grid of :func:`next_state_action`, its finite-difference steps h and the
    probe offsets [0; diag(h)], built once per action box (read-only arrays)."""
    low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
    key = (low.tobytes(), high.tobytes(), grid_points)
    if key not in _GRIDS:
        m = len(low)
        axes = [np.linspace(lo, hi, grid_points) for lo, hi in zip(low, high, strict=True)]
        cands = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, m)
        h = 1e-6 * (high - low)
        probe = np.vstack([np.zeros(m), np.diag(h)])
        for arr in (cands, h, probe):
            arr.flags.writeable = False
        _GRIDS[key] = (cands, h, probe)
    return _GRIDS[key]
