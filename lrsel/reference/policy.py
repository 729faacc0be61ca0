"""The reference as a time-varying feedback policy, u(k) = clip(ū(k) + K(k) (x(k) − x̄(k))),
evaluated on the task's dm_control environment itself.

x is the full physics state [qpos, qvel] (for the arm including the rotors behind the
backlash); periodic components of x − x̄ are wrapped to [−π, π). The upright pendulum is
unstable (errors grow ≈ ×1.4 per control period), so the open-loop ū alone falls over under
any perturbation; the gains K (from the last iLQR backward pass) keep it on x̄.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lrsel.rewards import wrap_angle


@dataclass
class FeedbackPolicy:
    X: np.ndarray  # (N+1, nx) nominal states x̄
    U: np.ndarray  # (N, nu) nominal controls ū
    K: np.ndarray  # (N, nu, nx) gains
    periodic_x: np.ndarray  # (nx,) bool
    u_low: np.ndarray
    u_high: np.ndarray

    def __call__(self, k: int, x: np.ndarray) -> np.ndarray:
        """u(k) for the physics state x at step k (the last gain is reused beyond N)."""
        k = min(k, self.U.shape[0] - 1)
        dx = np.asarray(x, dtype=float) - self.X[k]
        dx[self.periodic_x] = wrap_angle(dx[self.periodic_x])
        return np.clip(self.U[k] + self.K[k] @ dx, self.u_low, self.u_high)

    def mirrored(self) -> FeedbackPolicy:
        """The policy of the reflected start x → −x, u → −u (the arm's mirror symmetry
        ψ → −ψ; the gains are unchanged since both maps are −I)."""
        return FeedbackPolicy(-self.X, -self.U, self.K, self.periodic_x, self.u_low, self.u_high)

    def to_dict(self) -> dict:
        return {
            "x_nominal": self.X.tolist(),
            "u_nominal": self.U.tolist(),
            "gains": self.K.tolist(),
            "periodic_x": self.periodic_x.tolist(),
            "u_low": self.u_low.tolist(),
            "u_high": self.u_high.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict) -> FeedbackPolicy:
        return cls(
            np.asarray(d["x_nominal"], dtype=float),
            np.asarray(d["u_nominal"], dtype=float),
            np.asarray(d["gains"], dtype=float),
            np.asarray(d["periodic_x"], dtype=bool),
            np.asarray(d["u_low"], dtype=float),
            np.asarray(d["u_high"], dtype=float),
        )


def physics_state(env) -> np.ndarray:
    """The full physics state [qpos, qvel] of a dm_control env."""
    d = env.physics.data
    return np.concatenate([d.qpos, d.qvel])


def run_trial(env, controller, start: int, gamma: float) -> dict:
    """One trial of ``env`` from its start number ``start`` under ``controller(k, x)``, x the
    physics state; returns the undiscounted and γ-discounted returns (Σ γ^k r(k+1)), the
    number of steps, whether it terminated and the final task state."""
    env.task.trial_index = start
    ts = env.reset()
    ret = disc = 0.0
    k = 0
    while not ts.last():
        ts = env.step(controller(k, physics_state(env)))
        ret += ts.reward
        disc += gamma**k * ts.reward
        k += 1
    return {
        "return": ret,
        "discounted_return": disc,
        "steps": k,
        "terminated": bool(ts.discount == 0.0),
        "final_state": env.physics.task_state().tolist(),
    }
