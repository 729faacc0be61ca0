"""One control step of a MuJoCo model as a discrete-time system x(k+1) = f(x(k), u(k)).

x is the full physics state [qpos, qvel] (the arm's rotors included), u is held for the
n_sub = control_period / timestep physics steps of one control step (zero-order hold). Batches
go through ``mujoco.rollout`` (C loop, one thread). The Jacobians A = ∂f/∂x, B = ∂f/∂u are
central finite differences of the whole control step, which equals the product of the
physics-step Jacobians but needs no per-substep Python calls.
"""

from __future__ import annotations

import mujoco
import numpy as np
from mujoco import rollout

from lrsel.rewards import wrap_angle

FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS


class ControlStep:
    """f(x, u): ``n_sub`` physics steps of ``model`` with the control u held (clipped to the
    actuator range by MuJoCo itself, as in the env).

    ``task_index`` maps x to the task state s = x[task_index] (periodic components wrapped
    to [−π, π) by the cost, not here); ``periodic`` flags the x components that are angles
    with no limit (the pendulum hinge), for state differences in feedback laws.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        n_sub: int,
        task_index: np.ndarray,
        periodic_x: np.ndarray | None = None,
    ) -> None:
        if model.na or mujoco.mj_stateSize(model, FULL) != 1 + model.nq + model.nv:
            raise ValueError("ControlStep supports models whose physics state is qpos, qvel")
        if model.nq != model.nv:
            raise ValueError("ControlStep needs nq == nv (hinge and slide joints only)")
        self.model = model
        self.data = mujoco.MjData(model)
        self._pool = rollout.Rollout(nthread=0)
        self.n_sub = int(n_sub)
        self.nx = model.nq + model.nv
        self.nu = model.nu
        self.task_index = np.asarray(task_index, dtype=int)
        limited = model.actuator_ctrllimited.astype(bool)
        rng = model.actuator_ctrlrange
        self.u_range = (
            np.where(limited, rng[:, 0], -np.inf),
            np.where(limited, rng[:, 1], np.inf),
        )
        self.periodic_x = (
            np.zeros(self.nx, dtype=bool) if periodic_x is None else np.asarray(periodic_x, bool)
        )

    def step_batch(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Next states f(X[i], U[i]) for a batch, X of shape (b, nx), U of shape (b, nu)."""
        X = np.atleast_2d(X)
        U = np.atleast_2d(U)
        full = np.zeros((X.shape[0], 1 + self.nx))
        full[:, 1:] = X
        ctrl = np.repeat(U[:, None, :], self.n_sub, axis=1)
        states, _ = self._pool.rollout(self.model, self.data, full, ctrl)
        return states[:, -1, 1:]

    def step(self, x: np.ndarray, u: np.ndarray, warm: bool = False) -> np.ndarray:
        """One control step from x with u, with the model's own ``mj_step``. ``warm`` keeps
        the constraint solver's warm start of the previous call, which makes a chain of
        calls reproduce ``rollout`` (and the env) exactly; otherwise it starts from zero."""
        d = self.data
        nq = self.model.nq
        d.time = 0.0
        d.qpos[:] = x[:nq]
        d.qvel[:] = x[nq:]
        if not warm:
            d.qacc_warmstart[:] = 0.0
        d.ctrl[:] = u
        mujoco.mj_step(self.model, d, self.n_sub)
        return np.concatenate([d.qpos, d.qvel])

    def rollout_batch(self, X0: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Open-loop states (b, N+1, nx) from starts X0 (b, nx) under controls U (b, N, nu)."""
        full = np.concatenate([np.zeros((X0.shape[0], 1)), X0], axis=1)
        ctrl = np.repeat(U, self.n_sub, axis=1)
        states, _ = self._pool.rollout(self.model, self.data, full, ctrl)
        return np.concatenate([X0[:, None], states[:, self.n_sub - 1 :: self.n_sub, 1:]], axis=1)

    def rollout(self, x0: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Open-loop states x(0..N) for controls U of shape (N, nu), in one rollout call."""
        return self.rollout_batch(np.asarray(x0, dtype=float)[None], U[None])[0]

    def jacobians(
        self, X: np.ndarray, U: np.ndarray, eps_x: float = 1e-6, eps_u: float = 1e-6
    ) -> tuple[np.ndarray, np.ndarray]:
        """Central differences A(k) = ∂f/∂x, B(k) = ∂f/∂u at (X[k], U[k]), shapes (N, nx, nx),
        (N, nx, nu); all 2 (nx + nu) N perturbed control steps in one batch."""
        N, nx, nu = U.shape[0], self.nx, self.nu
        X = X[:N]
        dx = np.eye(nx) * eps_x
        du = np.eye(nu) * eps_u
        # MuJoCo clamps the control to its range: at a bound, difference one-sidedly inwards.
        lo, hi = self.u_range
        u_plus = np.minimum(U[:, None] + du, hi)
        u_minus = np.maximum(U[:, None] - du, lo)
        Xp = np.concatenate(
            [X[:, None] + dx, X[:, None] - dx, np.repeat(X[:, None], 2 * nu, axis=1)], axis=1
        )
        Up = np.concatenate([np.repeat(U[:, None], 2 * nx, axis=1), u_plus, u_minus], axis=1)
        F = self.step_batch(Xp.reshape(-1, nx), Up.reshape(-1, nu)).reshape(N, -1, nx)
        A = (F[:, :nx] - F[:, nx : 2 * nx]).transpose(0, 2, 1) / (2 * eps_x)
        width = np.einsum("kii->ki", u_plus - u_minus)[:, None, :]
        B = (F[:, 2 * nx : 2 * nx + nu] - F[:, 2 * nx + nu :]).transpose(0, 2, 1) / width
        return A, B

    def difference(self, x: np.ndarray, x_ref: np.ndarray) -> np.ndarray:
        """x − x_ref with periodic components wrapped to [−π, π)."""
        d = np.asarray(x, dtype=float) - x_ref
        d[..., self.periodic_x] = wrap_angle(d[..., self.periodic_x])
        return d

    def closed_loop(self, X0: np.ndarray, policy, horizon: int) -> tuple[np.ndarray, np.ndarray]:
        """Simulate a batch in lockstep under ``policy(k, X) -> U`` (vectorised over the
        batch); returns states (b, N+1, nx) and controls (b, N, nu)."""
        X = np.empty((X0.shape[0], horizon + 1, self.nx))
        U = np.empty((X0.shape[0], horizon, self.nu))
        X[:, 0] = X0
        for k in range(horizon):
            U[:, k] = policy(k, X[:, k])
            X[:, k + 1] = self.step_batch(X[:, k], U[:, k])
        return X, U
