"""Variants: named sets of effects applied to a task's model (MjSpec edits) or environment.

An effect is a parameterised change with a documented meaning. ``model`` effects edit the
``mujoco.MjSpec`` before it is compiled; ``env`` effects change how the dm_control
``Environment`` is built. The model-mismatch variants extend ``EFFECTS``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import mujoco

from lrsel.errors import UserError, unknown
from lrsel.spec import TaskSpec


@dataclass(frozen=True)
class Effect:
    name: str
    description: str
    domains: tuple[str, ...]
    apply_model: Callable[[mujoco.MjSpec, Any], None] | None = None
    env_option: str | None = None


def _make_ideal(spec: mujoco.MjSpec, on: Any) -> None:
    """Keep only the rigid two-link core: no rotors, backlash, friction, damping, armature."""
    if not on:
        return
    for i in (1, 2):
        spec.actuator(f"tau{i}").target = f"psi{i}"
        spec.delete(spec.tendon(f"gap{i}"))
        spec.delete(spec.body(f"rotor{i}"))
    for joint in spec.joints:
        joint.frictionloss = 0.0
        joint.damping = [0.0, 0.0, 0.0]
        joint.armature = 0.0
    # Without friction constraints RK4 is cheap and 4th-order accurate, which lets the core
    # be compared with the textbook manipulator equations to 1e-4 rad.
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4


def _set_backlash(spec: mujoco.MjSpec, half_width: Any) -> None:
    """Backlash half-width δ in rad (the gap is [−δ, δ]); 0 removes the gap's play."""
    delta = float(half_width)
    if not delta >= 0:
        raise UserError(f"backlash half-width must be >= 0 rad, got {half_width!r}")
    for i in (1, 2):
        spec.tendon(f"gap{i}").range = [-delta, delta]


def _positive(name: str, value: Any) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = float("nan")
    if not x > 0:
        raise UserError(f"effect {name} needs a positive number, got {value!r}")
    return x


EFFECTS: dict[str, Effect] = {
    "ideal": Effect(
        "ideal",
        "rigid-body core only (no friction, backlash, armature), RK4",
        ("arm",),
        _make_ideal,
    ),
    "backlash": Effect(
        "backlash", "gearbox backlash half-width delta in rad", ("arm",), _set_backlash
    ),
    "control_period": Effect(
        "control_period",
        "control period in s (a multiple of the time step)",
        ("pendulum", "arm"),
        env_option="control_period",
    ),
}


@dataclass(frozen=True)
class ResolvedVariant:
    """A variant turned into model edits and environment options."""

    name: str
    effects: dict[str, Any]
    env_options: dict[str, Any]

    def edit(self, spec: mujoco.MjSpec) -> None:
        for name, value in self.effects.items():
            effect = EFFECTS[name]
            if effect.apply_model is not None:
                effect.apply_model(spec, value)


def resolve_variant(task: TaskSpec, name: str) -> ResolvedVariant:
    """Look up variant ``name`` of ``task`` and validate its effects."""
    variant = task.variant(name)
    env_options: dict[str, Any] = {}
    for effect_name, value in variant.effects.items():
        if effect_name not in EFFECTS:
            raise unknown(f"effect in variant {name!r}", effect_name, EFFECTS)
        effect = EFFECTS[effect_name]
        if task.domain not in effect.domains:
            raise UserError(f"effect {effect_name!r} does not apply to the {task.domain} domain")
        if effect.env_option is not None:
            env_options[effect.env_option] = _positive(effect_name, value)
    return ResolvedVariant(name, dict(variant.effects), env_options)
