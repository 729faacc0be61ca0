"""The DC-motor pendulum (``models/pendulum.xml``; Table 4-1, eq. 4-11)."""

from __future__ import annotations

import numpy as np

from lrsel.domains.base import Domain, ReferenceRecipe
from lrsel.domains.physics import TaskPhysics
from lrsel.rewards import wrap_angle
from lrsel.variants import Effect, scale, scale_gainprm, scale_length, scale_mass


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


# -- what the rest of lrsel asks the domain -----------------------------------------------
def _reference_seeds(problem) -> tuple[dict, dict]:
    """Heuristic swing-ups (bang-bang, energy pumping) as iLQR seeds."""
    from lrsel.domains.pendulum_swings import heuristic_swings

    swings = heuristic_swings(problem)
    extra = {
        "heuristics": {name: {"return": R, "params": p} for name, (R, p, _, _) in swings.items()}
    }
    return {name: (R, U) for name, (R, _, _, U) in swings.items()}, extra


def _swings(states: np.ndarray) -> int | None:
    """The swing count M5 of a trial's states (``pendulum_swings.count_swings``)."""
    from lrsel.domains.pendulum_swings import count_swings

    return count_swings(states[:, 0], states[:, 1])


def _value_iteration_check(problem, optimum: float, grid=None) -> dict:
    """Grid value iteration on the same control step: an independent optimum."""
    from lrsel.reference.value_iteration import value_iteration

    vi = value_iteration(problem, grid)
    gap = optimum - vi.greedy_return
    return {"value_iteration": {**vi.summary(), "gap_to_optimiser": gap,
                                "relative_gap": gap / abs(optimum)}}  # fmt: skip


DOMAIN = Domain(
    name="pendulum",
    physics=PendulumPhysics,
    state_dim=2,
    action_dim=1,
    drive_joints=("hinge",),
    required={"joint": ("hinge",), "actuator": ("motor",), "body": ("pole",)},
    effects=(
        Effect("mass", "pendulum mass scale (inertia scales with it)", scale, scale_mass("pole")),
        Effect(
            "length",
            "pendulum length scale (COM distance; inertia x s^2)",
            scale,
            scale_length("pole"),
        ),
        Effect(
            "motor_K",
            "DC motor constant K scale (torque and back-EMF)",
            scale,
            scale_gainprm("motor", 1),
        ),
        Effect("motor_R", "DC motor resistance R scale", scale, scale_gainprm("motor", 0)),
    ),  # fmt: skip
    reference=ReferenceRecipe(
        seeds=_reference_seeds,
        ilqr={"max_iter": 200, "tol": 1e-8},
        cross_check=_value_iteration_check,
    ),
    swings=_swings,
)
