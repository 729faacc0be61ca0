"""The DC-motor pendulum (``models/pendulum.xml``; Table 4-1, eq. 4-11)."""

from __future__ import annotations

import numpy as np

from lrsel.domains.base import TaskPhysics
from lrsel.rewards import wrap_angle


class PendulumPhysics(TaskPhysics):
    """Physics of the pendulum. Task state s = [θ, ω]: θ in rad wrapped to [−π, π) with 0
    upright, ω in rad/s (``task_state()``, ``set_task_state(s)``; ``get_state()`` and
    ``set_state(x)`` are dm_control's full physics state, see ``TaskPhysics``).
    """

    state_names = ("theta", "omega")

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

    def task_state(self) -> np.ndarray:
        return np.array([wrap_angle(self.data.qpos[0]), self.data.qvel[0]])

    def _write_task_state(self, s: np.ndarray) -> None:
        self.data.qpos[0], self.data.qvel[0] = s
