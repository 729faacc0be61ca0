"""What a domain knows about itself: its physics, its MJCF's names, its model effects and how
its optimal-control references are seeded. Nothing outside ``lrsel.domains`` names a joint,
tendon or body, or branches on a domain name."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import mujoco

if TYPE_CHECKING:
    from lrsel.spec import TaskSpec
    from lrsel.variants import Effect


@dataclass(frozen=True)
class ReferenceRecipe:
    """How ``lrsel reference`` optimises a start of this domain's tasks.

    ``seeds(problem)`` → (name → (seed return, U0), extra record entries); ``ilqr`` the
    options of ``lrsel.reference.ilqr.ilqr``; ``cross_check`` an optional independent check
    of the first start's optimum, ``(problem, optimum return, key) → record entry``."""

    seeds: Callable[[Any], tuple[dict, dict]]
    ilqr: dict[str, Any]
    cross_check: Callable[..., dict] | None = None


@dataclass(frozen=True)
class Domain:
    """One domain: ``physics`` (a dm_control ``Physics`` subclass with the task-state
    accessors), ``state_dim``/``action_dim`` of its tasks, ``drive_joints`` (where drive
    friction and rotor inertia act), ``required`` MJCF elements by kind, its own model
    ``effects``, its ``reference`` recipe and ``swings``: the number of swings of a trial's
    state trajectory (rows s(0)..s(T)), ``None`` where not defined for that trajectory; the
    field is ``None`` for a domain without swings."""

    name: str
    physics: type
    state_dim: int
    action_dim: int
    drive_joints: tuple[str, ...]
    required: dict[str, tuple[str, ...]]
    effects: tuple[Effect, ...] = field(default=())
    reference: ReferenceRecipe | None = None
    swings: Callable[[Any], int | None] | None = None

    def model_problem(self, spec: TaskSpec) -> str | None:
        """Why the task's model does not fit this domain (missing elements, wrong sizes), or
        ``None`` if it does."""
        if spec.state_dim != self.state_dim or spec.action_dim != self.action_dim:
            return (
                f"domain {self.name} has {self.state_dim} state and {self.action_dim} action "
                f"components, the task declares {spec.state_dim} and {spec.action_dim}"
            )
        try:
            mj = mujoco.MjSpec.from_file(str(spec.model))
        except Exception as exc:  # noqa: BLE001 - any parser failure is the file's problem
            return f"is not a valid MJCF model ({str(exc).splitlines()[0]})"
        finders = {"joint": mj.joint, "actuator": mj.actuator, "body": mj.body,
                   "tendon": mj.tendon, "site": mj.site}  # fmt: skip
        for kind, names in self.required.items():
            for name in names:
                if finders[kind](name) is None:
                    return f"lacks the {kind} {name!r} that domain {self.name} needs"
        if len(mj.actuators) != self.action_dim:
            return f"has {len(mj.actuators)} actuators, domain {self.name} needs {self.action_dim}"
        return None
