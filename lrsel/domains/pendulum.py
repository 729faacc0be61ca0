"""The DC-motor pendulum (``models/pendulum.xml``; Table 4-1, eq. 4-11)."""

from __future__ import annotations

import numpy as np
from dm_control import mujoco

from lrsel.rewards import wrap_angle


class PendulumPhysics(mujoco.Physics):
    """Physics of the pendulum. Task state s = [θ, ω]: θ in rad wrapped to [−π, π) with 0
    upright, ω in rad/s.

    ``state()`` and ``set_state(s)`` speak the task state; ``get_state()`` (and
    ``set_state(x, sig=...)``) keep dm_control's full-physics-state meaning.
    """

    def angle(self) -> float:
        """θ in rad, wrapped to [−π, π); 0 is upright."""
        return float(wrap_angle(self.data.qpos[0]))

    def angular_velocity(self) -> float:
        """ω = θ' in rad/s."""
        return float(self.data.qvel[0])

    def voltage(self) -> float:
        """Motor voltage u in V actually applied (the control clamped to its range)."""
        lo, hi = self.model.actuator_ctrlrange[0]
        return float(np.clip(self.data.ctrl[0], lo, hi))

    def motor_torque(self) -> float:
        """Motor torque (K/R) u − (K²/R) ω in N m."""
        return float(self.data.actuator_force[0])

    def state(self) -> np.ndarray:
        return np.array([wrap_angle(self.data.qpos[0]), self.data.qvel[0]])

    def set_state(self, state, sig=None) -> None:
        """Set s = [θ, ω] (or, with ``sig``, dm_control's full physics state)."""
        if sig is not None:
            return super().set_state(state, sig)
        s = np.asarray(state, dtype=float)
        if s.shape != (2,) or not np.all(np.isfinite(s)):
            raise ValueError(
                f"pendulum state must be 2 finite numbers [theta, omega], got {state!r}"
            )
        self.data.qpos[0], self.data.qvel[0] = s
        self.forward()
