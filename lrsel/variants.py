"""Variants: named, documented sets of effects applied to a task's model or environment.

An effect is a parameterised change with a documented meaning:

* ``model`` effects edit the ``mujoco.MjSpec`` before it is compiled (masses, lengths,
  friction, rotor inertia, backlash, motor constants, actuator gain, the ``ideal`` arm);
* ``env`` effects wrap the dm_control environment (``lrsel.wrappers``): control period,
  action delay, sensor noise, encoder quantisation, faulty readings, finite-difference
  velocity, and whether the reward is computed from the true or the measured state.

Variants are named in the task spec (``[variants.NAME]`` with an ``effects`` table) or
given inline: ``"friction=2x,delay=1"``, or a named variant plus effects, ``"setup,delay=2"``
(later items override earlier ones). Values of the form ``Nx`` scale the nominal value;
plain numbers for friction, damping and rotor inertia are added to it (SI units).

Values are checked against sanity bounds, not physical limits: a scale factor lies in
``SCALE_RANGE`` (``0x`` also switches friction, damping or rotor inertia off), an added
amount or a noise standard deviation is at most ``AMOUNT_MAX`` (SI or state units), an
angle (backlash, quantisation, fault offset) at most π rad, and a delay or a fault lasts
fewer control steps than a trial. The control period must be a multiple of the model's time
step (checked when the model is compiled) and at most the trial; one that does not divide
the trial gives ⌈T/period⌉ steps, the last ending after T (dm_control's rule).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from lrsel.errors import UserError, unknown
from lrsel.spec import TaskSpec, Variant

# Joints where each domain's drive friction and rotor inertia act.
DRIVE_JOINTS = {"pendulum": ("hinge",), "arm": ("motor1", "motor2")}

SCALE_RANGE = (1e-3, 1e3)  # accepted scale factors Nx
AMOUNT_MAX = 1e3  # largest added amount (N m, N m s, kg m^2) or noise std (state units)
ANGLE_MAX = math.pi  # largest backlash half-width, encoder resolution or fault jump, rad


# -- value parsers --------------------------------------------------------------------
def _number(name: str, value: Any) -> float:
    if isinstance(value, bool):
        raise UserError(f"effect {name} needs a number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise UserError(f"effect {name} needs a number, got {value!r}") from None
    if not math.isfinite(x):
        raise UserError(f"effect {name} needs a finite number, got {value!r}")
    return x


def _bounded(name: str, value: Any, high: float, what: str) -> float:
    x = _number(name, value)
    if not 0 <= x <= high:
        raise UserError(f"effect {name} needs {what} in [0, {high:g}], got {value!r}")
    return x


def _scale(name: str, value: Any) -> float:
    """A scale factor ``N`` or ``Nx`` within ``SCALE_RANGE``."""
    x = _number(name, str(value).strip().removesuffix("x"))
    low, high = SCALE_RANGE
    if not low <= x <= high:
        raise UserError(f"effect {name} needs a scale factor in [{low:g}, {high:g}], got {value!r}")
    return x


def _duration(name: str, value: Any) -> float:
    x = _number(name, value)
    if not x > 0:
        raise UserError(f"effect {name} needs a positive number of seconds, got {value!r}")
    return x


def _radians(name: str, value: Any) -> float:
    return _bounded(name, value, ANGLE_MAX, "an angle (rad)")


def _scale_or_add(name: str, value: Any) -> tuple[str, float]:
    """``"2x"`` → ("scale", 2.0) (``0x`` allowed: off); ``0.01`` → ("add", 0.01)."""
    text = str(value).strip()
    if text.endswith("x"):
        return "scale", 0.0 if _number(name, text[:-1]) == 0 else _scale(name, text)
    return "add", _bounded(name, text, AMOUNT_MAX, "an added amount (SI units)")


def _steps(name: str, value: Any) -> int:
    x = _number(name, value)
    if x < 0 or x != int(x):
        raise UserError(f"effect {name} needs a whole number of steps >= 0, got {value!r}")
    return int(x)


def _flag(name: str, value: Any) -> bool:
    text = str(value).strip().lower()
    if text in ("1", "true", "yes", "on"):
        return True
    if text in ("0", "false", "no", "off"):
        return False
    raise UserError(f"effect {name} needs true or false, got {value!r}")


def _probability(name: str, value: Any) -> float:
    x = _number(name, value)
    if not 0 <= x <= 1:
        raise UserError(f"effect {name} needs a probability in [0, 1], got {value!r}")
    return x


def _angle(name: str, value: Any) -> float:
    """An angle in rad, or in degrees with a ``deg`` suffix (``"1deg"``), at most π rad."""
    text = str(value).strip()
    if text.endswith("deg"):
        return _radians(name, math.radians(_number(name, text[:-3])))
    return _radians(name, text)


def _sigmas(name: str, value: Any) -> tuple[float, ...]:
    """One standard deviation for every state component, or one per component
    (a TOML list, or ``"0.01:0.1"`` inline), in the components' units."""
    parts = value if isinstance(value, (list, tuple)) else str(value).split(":")
    return tuple(_bounded(name, p, AMOUNT_MAX, "a standard deviation") for p in parts)


def _choice(*options: str) -> Callable[[str, Any], str]:
    def parse(name: str, value: Any) -> str:
        if str(value) not in options:
            raise UserError(f"effect {name} must be one of {', '.join(options)}, got {value!r}")
        return str(value)

    return parse


# -- model edits ----------------------------------------------------------------------
def _apply_scale_or_add(current: float, op: tuple[str, float]) -> float:
    kind, x = op
    return current * x if kind == "scale" else current + x


def _friction_joints(spec: mujoco.MjSpec, op, domain: str) -> list:
    """``Nx`` acts on every joint, an added amount on the drive joints only (the arm's
    gearbox, the pendulum's motor hinge)."""
    return spec.joints if op[0] == "scale" else [spec.joint(j) for j in DRIVE_JOINTS[domain]]


def _edit_friction(spec: mujoco.MjSpec, op, domain: str) -> None:
    """Coulomb friction (N m) on ``_friction_joints``."""
    for j in _friction_joints(spec, op, domain):
        j.frictionloss = _apply_scale_or_add(j.frictionloss, op)


def _edit_damping(spec: mujoco.MjSpec, op, domain: str) -> None:
    """Viscous damping (N m s) on ``_friction_joints``."""
    for j in _friction_joints(spec, op, domain):
        j.damping = [_apply_scale_or_add(j.damping[0], op), 0.0, 0.0]


def _edit_rotor_inertia(spec: mujoco.MjSpec, op, domain: str) -> None:
    """Reflected rotor (gearbox) inertia on the drive joints, armature in kg m²."""
    for name in DRIVE_JOINTS[domain]:
        j = spec.joint(name)
        j.armature = _apply_scale_or_add(j.armature, op)


def _edit_backlash(spec: mujoco.MjSpec, delta: float, domain: str) -> None:
    """Backlash half-width δ in rad (the gap is [−δ, δ])."""
    for i in (1, 2):
        spec.tendon(f"gap{i}").range = [-delta, delta]


def _edit_ideal(spec: mujoco.MjSpec, on: bool, domain: str) -> None:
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


def _scale_mass(body: str) -> Callable:
    def edit(spec: mujoco.MjSpec, s: float, domain: str) -> None:
        """Mass × s, with the inertia about the centre of mass × s (same shape, denser)."""
        b = spec.body(body)
        b.mass = b.mass * s
        b.inertia = np.asarray(b.inertia) * s

    return edit


def _scale_length(body: str, children: tuple[str, ...], sites: tuple[str, ...]) -> Callable:
    def edit(spec: mujoco.MjSpec, s: float, domain: str) -> None:
        """Link length × s: centre of mass, geometry and what the link carries move out
        with it; the inertia about the centre of mass × s² (same mass)."""
        b = spec.body(body)
        b.ipos = np.asarray(b.ipos) * s
        b.inertia = np.asarray(b.inertia) * s * s
        for g in b.geoms:
            g.fromto = np.asarray(g.fromto) * s
            g.pos = np.asarray(g.pos) * s
        for child in children:
            spec.body(child).pos = np.asarray(spec.body(child).pos) * s
        for site in sites:
            spec.site(site).pos = np.asarray(spec.site(site).pos) * s

    return edit


def _scale_motor(index: int) -> Callable:
    def edit(spec: mujoco.MjSpec, s: float, domain: str) -> None:
        """DC motor parameter × s (gainprm holds [R, K])."""
        spec.actuator("motor").gainprm[index] *= s

    return edit


def _scale_gain(spec: mujoco.MjSpec, s: float, domain: str) -> None:
    """Actuator gain × s, as the transmission ratio (gear): the arm's torque per command; for
    the DC motor both the torque per volt and the back-EMF, as a gearbox error would."""
    for a in spec.actuators:
        a.gear[0] *= s


@dataclass(frozen=True)
class Effect:
    """A documented, parameterised change; ``edit`` for model effects, else an env effect."""

    name: str
    description: str
    domains: tuple[str, ...]
    parse: Callable[[str, Any], Any]
    edit: Callable[[mujoco.MjSpec, Any, str], None] | None = None


P, A = ("pendulum",), ("arm",)
BOTH = ("pendulum", "arm")
EFFECTS: dict[str, Effect] = {
    e.name: e
    for e in [
        Effect(
            "ideal",
            "rigid-body core only (no friction, backlash, armature), RK4",
            A,
            _flag,
            _edit_ideal,
        ),
        Effect("backlash", "gearbox backlash half-width delta, rad", A, _radians, _edit_backlash),
        Effect(
            "friction",
            "Coulomb friction: Nx scales all, a number adds N m on the drive",
            BOTH,
            _scale_or_add,
            _edit_friction,
        ),
        Effect(
            "damping",
            "viscous damping: Nx scales all, a number adds N m s on the drive",
            BOTH,
            _scale_or_add,
            _edit_damping,
        ),
        Effect(
            "rotor_inertia",
            "gearbox/rotor inertia on the drive: Nx or added kg m^2",
            BOTH,
            _scale_or_add,
            _edit_rotor_inertia,
        ),
        Effect(
            "mass",
            "pendulum mass scale (inertia scales with it)",
            P,
            _scale,
            _scale_mass("pole"),
        ),
        Effect(
            "length",
            "pendulum length scale (COM distance; inertia x s^2)",
            P,
            _scale,
            _scale_length("pole", (), ()),
        ),
        Effect("mass1", "link 1 mass scale", A, _scale, _scale_mass("link1")),
        Effect("mass2", "link 2 mass scale", A, _scale, _scale_mass("link2")),
        Effect(
            "length1",
            "link 1 length scale (moves the elbow)",
            A,
            _scale,
            _scale_length("link1", ("rotor2", "link2"), ()),
        ),
        Effect("length2", "link 2 length scale", A, _scale, _scale_length("link2", (), ("tip",))),
        Effect(
            "motor_K",
            "DC motor constant K scale (torque and back-EMF)",
            P,
            _scale,
            _scale_motor(1),
        ),
        Effect("motor_R", "DC motor resistance R scale", P, _scale, _scale_motor(0)),
        Effect("gain", "actuator gain (transmission) scale", BOTH, _scale, _scale_gain),
        Effect(
            "control_period",
            "control (sampling) period in s, a multiple of the time step",
            BOTH,
            _duration,
        ),
        Effect("delay", "action delay in control steps", BOTH, _steps),
        Effect(
            "noise", "Gaussian sensor noise std per state component (one, or a:b:..)", BOTH, _sigmas
        ),
        Effect("quantisation", "encoder resolution of the angles, rad or Ndeg", BOTH, _angle),
        Effect(
            "faults", "probability per sample that an angle reading is faulty", BOTH, _probability
        ),
        Effect(
            "fault_offset",
            "size of a faulty reading's jump, rad (default 1.5)",
            BOTH,
            _radians,
        ),
        Effect("fault_length", "consecutive samples a fault lasts (default 1)", BOTH, _steps),
        Effect(
            "fd_velocity", "velocities by finite differences of the measured angles", BOTH, _flag
        ),
        Effect(
            "reward_from",
            "reward and termination from the true or the observed state",
            BOTH,
            _choice("true", "observed"),
        ),
    ]
}
ENV_EFFECTS = {name for name, e in EFFECTS.items() if e.edit is None}


@dataclass(frozen=True)
class ResolvedVariant:
    """A validated variant: its model edits and its environment options."""

    name: str
    effects: dict[str, Any]
    env_options: dict[str, Any] = field(default_factory=dict)
    domain: str = ""

    def edit(self, spec: mujoco.MjSpec) -> None:
        for name, value in self.effects.items():
            effect = EFFECTS[name]
            if effect.edit is not None:
                effect.edit(spec, value, self.domain)


def parse_inline(task: TaskSpec, text: str) -> Variant:
    """``"setup,delay=2"`` → a Variant merging named variants and effects left to right."""
    effects: dict[str, Any] = {}
    descriptions = []
    for item in (x.strip() for x in text.split(",")):
        if not item:
            raise UserError(f"empty item in variant {text!r}")
        key, sep, value = item.partition("=")
        if sep:
            effects[key.strip()] = value.strip()
            descriptions.append(item)
        else:
            named = task.variant(item)
            effects.update(named.effects)
            descriptions.append(named.description)
    return Variant(text, "; ".join(descriptions), effects)


def resolve_variant(task: TaskSpec, name: str) -> ResolvedVariant:
    """Look up (or parse inline) variant ``name`` of ``task`` and validate its effects."""
    if name in task.variants:
        variant = task.variants[name]
    elif "=" in name or "," in name:
        variant = parse_inline(task, name)
    else:
        raise unknown(f"variant of {task.name}", name, list(task.variants) + ["EFFECT=VALUE,..."])
    parsed: dict[str, Any] = {}
    for effect_name, value in variant.effects.items():
        if effect_name not in EFFECTS:
            raise unknown(f"effect in variant {variant.name!r}", effect_name, EFFECTS)
        effect = EFFECTS[effect_name]
        if task.domain not in effect.domains:
            raise UserError(f"effect {effect_name!r} does not apply to the {task.domain} task")
        parsed[effect_name] = effect.parse(effect_name, value)
    noise = parsed.get("noise")
    if noise is not None and len(noise) not in (1, task.state_dim):
        raise UserError(f"effect noise needs 1 or {task.state_dim} values, got {len(noise)}")
    _check_timing(task, parsed)
    env = {k: v for k, v in parsed.items() if k in ENV_EFFECTS}
    return ResolvedVariant(variant.name, parsed, env, task.domain)


def _check_timing(task: TaskSpec, parsed: dict[str, Any]) -> None:
    """The control period fits in a trial; delays and faults are shorter than a trial."""
    period = parsed.get("control_period", task.control_period)
    if period > task.time_limit:
        raise UserError(
            f"effect control_period must be at most the {task.time_limit:g} s trial, got {period:g}"
        )
    steps = math.ceil(task.time_limit / period - 1e-9)
    for name in ("delay", "fault_length"):
        if parsed.get(name, 0) >= steps:
            raise UserError(
                f"effect {name} must be shorter than a trial ({steps} control steps of "
                f"{period:g} s), got {parsed[name]}"
            )


def describe_variant(task: TaskSpec, name: str) -> dict[str, Any]:
    """JSON-ready record of a variant: name, description, effects as given and as parsed."""
    variant = task.variants[name] if name in task.variants else parse_inline(task, name)
    resolved = resolve_variant(task, name)
    return {
        "name": name,
        "description": variant.description,
        "effects": dict(variant.effects),
        "resolved": {
            k: list(v) if isinstance(v, tuple) else v for k, v in resolved.effects.items()
        },
    }
