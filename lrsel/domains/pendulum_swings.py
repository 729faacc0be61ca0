"""Heuristic pendulum swing-ups, each followed by an LQR catch near upright, and the swing
count of a trajectory (``count_swings``, THESIS-AC metric M5).

Families (their free parameters searched on the MuJoCo model, so they are good heuristics):
  * bang-bang with one or two reversals: u = σ u_max, then −σ u_max from step t1, then
    σ u_max from step t2 (two reversals), until the catch;
  * energy pumping: u = sat(k_E (E_ref − E) ω), with E = ½ J ω² + M g l (cos θ − 1) the
    energy relative to upright rest (0), J, M, g, l read from the MuJoCo model.
Catch: once |θ| < θ_c, u = sat(K x) with the discounted LQR gain of the control step
linearised at upright (``lqr.discounted_lqr``). Every candidate runs in lockstep through
``ControlStep.closed_loop``; the returns are those of the task's reward.
"""

from __future__ import annotations

import mujoco
import numpy as np

from lrsel.reference.lqr import discounted_lqr
from lrsel.reference.problem import TrialProblem
from lrsel.rewards import wrap_angle

CATCH_ANGLES = (0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.4)  # θ_c in rad
SWING_TOP = 0.3  # rad: a swing-up has arrived once |θ| < this
SWING_DEAD_BAND = 0.5  # rad/s: |ω| below this is neither direction (jitter at rest)


def count_swings(theta: np.ndarray, omega: np.ndarray) -> int | None:
    """Swings of a trajectory θ(k), ω(k) (rad, rad/s; from the trial's start) before it
    first comes within ``SWING_TOP`` of upright: 1 + the number of reversals of ω, where a
    reversal is ω going from above +0.5 rad/s to below −0.5 rad/s or back (the dead band
    ignores jitter at rest). A pull to one side and a reversal to the top counts 2 (Fig.
    6-3's description). ``None`` if the trajectory never comes near the top: the count of
    a swing-up that did not happen is not defined. THESIS-AC §0.6, M5 (the thesis itself
    does not define a swing)."""
    near = np.flatnonzero(np.abs(wrap_angle(np.asarray(theta, dtype=float))) < SWING_TOP)
    if near.size == 0:
        return None
    w = np.asarray(omega, dtype=float)[: near[0]]
    direction = np.sign(w) * (np.abs(w) > SWING_DEAD_BAND)
    signs = direction[direction != 0]
    return 1 + int(np.count_nonzero(signs[1:] != signs[:-1]))


def upright_lqr(problem: TrialProblem) -> np.ndarray:
    """LQR gain K (nu, nx) of the control step linearised at x = 0, u = 0."""
    f = problem.dynamics
    A, B = f.jacobians(np.zeros((1, f.nx)), np.zeros((1, f.nu)))
    Q = np.zeros((f.nx, f.nx))
    Q[f.task_index, f.task_index] = problem.reward.Q
    return discounted_lqr(A[0], B[0], Q, np.diag(problem.reward.P), problem.gamma)[1]


def pendulum_energy_terms(model: mujoco.MjModel) -> tuple[float, float]:
    """(J, M g l) of a one-hinge pendulum model: hinge inertia in kg m² (mass matrix) and
    the gravity torque amplitude in N m."""
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, d, M)
    mgl = float(model.body_mass[1] * -model.opt.gravity[2] * np.linalg.norm(model.body_ipos[1]))
    return float(M[0, 0]), mgl


def _catching(problem: TrialProblem, theta_c: np.ndarray, swing):
    """A batched policy: ``swing(k, X)`` until |θ| < θ_c (per candidate), then LQR."""
    K = upright_lqr(problem)
    lo, hi = problem.u_low, problem.u_high

    def policy(k: int, X: np.ndarray) -> np.ndarray:
        dx = X.copy()
        dx[:, 0] = wrap_angle(dx[:, 0])
        near = np.abs(dx[:, 0]) < theta_c
        return np.clip(np.where(near[:, None], dx @ K.T, swing(k, X)), lo, hi)

    return policy


def search_bang_bang(problem: TrialProblem, reversals: int, stride: int = 2, t_max: int = 40):
    """Best bang-bang swing with 1 or 2 reversals; switching steps on a grid of ``stride``,
    then refined to single steps around the best. Returns (return, params, X, U)."""
    u_max = float(problem.u_high[0])

    def run(cands: np.ndarray):
        t1, t2, tc = cands[:, 0], cands[:, 1], cands[:, 2]

        def swing(k, X):
            sign = np.where(k < t1, 1.0, np.where(k < t2, -1.0, 1.0))
            return (sign * u_max)[:, None]

        x0 = np.repeat(problem.x0[None], len(cands), axis=0)
        X, U = problem.dynamics.closed_loop(x0, _catching(problem, tc, swing), problem.horizon)
        R = problem.batch_returns(X, U)
        i = int(np.argmax(R))
        return R[i], cands[i], X[i], U[i]

    def grid(t1s, t2s):
        out = []
        for t1 in t1s:
            for t2 in t2s if reversals == 2 else [10**6]:
                if t2 > t1:
                    out.extend([t1, t2, tc] for tc in CATCH_ANGLES)
        return np.array(out, dtype=float)

    coarse = np.arange(1, t_max, stride)
    best = run(grid(coarse, coarse))
    t1, t2 = int(best[1][0]), int(best[1][1])
    fine1 = np.arange(max(1, t1 - stride), t1 + stride + 1)
    fine2 = np.arange(max(2, t2 - stride), t2 + stride + 1) if reversals == 2 else [10**6]
    best = max(best, run(grid(fine1, fine2)), key=lambda b: b[0])
    R, (t1, t2, tc), X, U = best
    params = {"t1": int(t1), "theta_catch": float(tc)}
    if reversals == 2:
        params["t2"] = int(t2)
    return float(R), params, X, U


def search_energy_pumping(problem: TrialProblem):
    """Best energy-pumping swing over gains k_E and reference energies E_ref ∈ M g l·[0, 0.3]
    (overshooting helps against the damping). Returns (return, params, X, U)."""
    J, mgl = pendulum_energy_terms(problem.dynamics.model)
    u_max = float(problem.u_high[0])
    gains = u_max / (mgl * np.logspace(-2, 2, 13))  # full voltage at |ΔE ω| = mgl·{0.01..100}
    offsets = np.linspace(0.0, 0.3, 4) * mgl
    cands = np.array([[g, e, tc] for g in gains for e in offsets for tc in CATCH_ANGLES])

    def swing(k, X):
        theta, omega = X[:, 0], X[:, 1]
        E = 0.5 * J * omega**2 + mgl * (np.cos(theta) - 1.0)
        u = cands[:, 0] * (cands[:, 1] - E) * omega
        u = np.where(np.abs(omega) < 1e-9, u_max, u)  # at rest: start the swing
        return u[:, None]

    x0 = np.repeat(problem.x0[None], len(cands), axis=0)
    X, U = problem.dynamics.closed_loop(x0, _catching(problem, cands[:, 2], swing), problem.horizon)
    R = problem.batch_returns(X, U)
    i = int(np.argmax(R))
    params = {"k_E": float(cands[i, 0]), "E_ref": float(cands[i, 1]), "theta_catch": cands[i, 2]}
    return float(R[i]), params, X[i], U[i]


def heuristic_swings(problem: TrialProblem) -> dict[str, tuple]:
    """All families: name → (return, params, X, U) of its best member."""
    return {
        "bang_bang_1": search_bang_bang(problem, 1),
        "bang_bang_2": search_bang_bang(problem, 2),
        "energy_pumping": search_energy_pumping(problem),
    }
