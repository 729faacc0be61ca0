"""Variants: named, documented sets of effects applied to a task's model or environment.

An effect is a parameterised change with a documented meaning:

* ``model`` effects edit the ``mujoco.MjSpec`` before it is compiled: friction, damping,
  rotor inertia and actuator gain here (on the joints each domain names as its drive), and
  each domain's own (masses, lengths, backlash, motor constants, the ``ideal`` arm), declared
  in ``lrsel.domains``;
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
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from lrsel.errors import UserError, unknown
from lrsel.spec import TaskSpec, Variant

if TYPE_CHECKING:
    from lrsel.domains.base import Domain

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


def scale(name: str, value: Any) -> float:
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


def radians(name: str, value: Any) -> float:
    return _bounded(name, value, ANGLE_MAX, "an angle (rad)")


def _scale_or_add(name: str, value: Any) -> tuple[str, float]:
    """``"2x"`` → ("scale", 2.0) (``0x`` allowed: off); ``0.01`` → ("add", 0.01)."""
    text = str(value).strip()
    if text.endswith("x"):
        return "scale", 0.0 if _number(name, text[:-1]) == 0 else scale(name, text)
    return "add", _bounded(name, text, AMOUNT_MAX, "an added amount (SI units)")


def _steps(name: str, value: Any) -> int:
    x = _number(name, value)
    if x < 0 or x != int(x):
        raise UserError(f"effect {name} needs a whole number of steps >= 0, got {value!r}")
    return int(x)


def flag(name: str, value: Any) -> bool:
    from lrsel.agents.params import parse_bool

    out = value if isinstance(value, bool) else parse_bool(str(value))
    if out is None:
        raise UserError(f"effect {name} needs true or false, got {value!r}")
    return out


def _probability(name: str, value: Any) -> float:
    x = _number(name, value)
    if not 0 <= x <= 1:
        raise UserError(f"effect {name} needs a probability in [0, 1], got {value!r}")
    return x


def _angle(name: str, value: Any) -> float:
    """An angle in rad, or in degrees with a ``deg`` suffix (``"1deg"``), at most π rad."""
    text = str(value).strip()
    if text.endswith("deg"):
        return radians(name, math.radians(_number(name, text[:-3])))
    return radians(name, text)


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


# -- model edits shared by every domain; each domain names its own elements ----------------
def _apply_scale_or_add(current: float, op: tuple[str, float]) -> float:
    kind, x = op
    return current * x if kind == "scale" else current + x


def _friction_joints(spec: mujoco.MjSpec, op, domain: Domain) -> list:
    """``Nx`` acts on every joint, an added amount on the domain's drive joints only (the
    arm's gearbox, the pendulum's motor hinge)."""
    return spec.joints if op[0] == "scale" else [spec.joint(j) for j in domain.drive_joints]


def _edit_friction(spec: mujoco.MjSpec, op, domain: Domain) -> None:
    """Coulomb friction (N m) on ``_friction_joints``."""
    for j in _friction_joints(spec, op, domain):
        j.frictionloss = _apply_scale_or_add(j.frictionloss, op)


def _edit_damping(spec: mujoco.MjSpec, op, domain: Domain) -> None:
    """Viscous damping (N m s) on ``_friction_joints``."""
    for j in _friction_joints(spec, op, domain):
        j.damping = [_apply_scale_or_add(j.damping[0], op), 0.0, 0.0]


def _edit_rotor_inertia(spec: mujoco.MjSpec, op, domain: Domain) -> None:
    """Reflected rotor (gearbox) inertia on the drive joints, armature in kg m²."""
    for name in domain.drive_joints:
        j = spec.joint(name)
        j.armature = _apply_scale_or_add(j.armature, op)


def _scale_gain(spec: mujoco.MjSpec, s: float, domain: Domain) -> None:
    """Actuator gain × s, as the transmission ratio (gear): the arm's torque per command; for
    the DC motor both the torque per volt and the back-EMF, as a gearbox error would."""
    for a in spec.actuators:
        a.gear[0] *= s


def scale_mass(body: str) -> Callable:
    """Edit: mass of ``body`` × s, with its inertia about the centre of mass × s."""

    def edit(spec: mujoco.MjSpec, s: float, domain: Domain) -> None:
        b = spec.body(body)
        b.mass = b.mass * s
        b.inertia = np.asarray(b.inertia) * s

    return edit


def scale_length(body: str, children: tuple[str, ...] = (), sites: tuple[str, ...] = ()):
    """Edit: length of link ``body`` × s. Its centre of mass, geometry and what it carries
    (``children`` bodies, ``sites``) move out with it; the inertia about the centre of mass
    × s² (same mass)."""

    def edit(spec: mujoco.MjSpec, s: float, domain: Domain) -> None:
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


def scale_gainprm(actuator: str, index: int) -> Callable:
    """Edit: entry ``index`` of the actuator's ``gainprm`` × s (e.g. a DC motor's [R, K])."""

    def edit(spec: mujoco.MjSpec, s: float, domain: Domain) -> None:
        spec.actuator(actuator).gainprm[index] *= s

    return edit


@dataclass(frozen=True)
class Effect:
    """A documented, parameterised change; ``edit`` for model effects, else an env effect.

    ``domains`` lists the domains it applies to (empty: every domain)."""

    name: str
    description: str
    parse: Callable[[str, Any], Any]
    edit: Callable[[mujoco.MjSpec, Any, Domain], None] | None = None
    domains: tuple[str, ...] = ()


GENERIC_EFFECTS: dict[str, Effect] = {
    e.name: e
    for e in [
        Effect(
            "friction",
            "Coulomb friction: Nx scales all, a number adds N m on the drive",
            _scale_or_add,
            _edit_friction,
        ),
        Effect(
            "damping",
            "viscous damping: Nx scales all, a number adds N m s on the drive",
            _scale_or_add,
            _edit_damping,
        ),
        Effect(
            "rotor_inertia",
            "gearbox/rotor inertia on the drive: Nx or added kg m^2",
            _scale_or_add,
            _edit_rotor_inertia,
        ),
        Effect("gain", "actuator gain (transmission) scale", scale, _scale_gain),
        Effect(
            "control_period",
            "control (sampling) period in s, a multiple of the time step",
            _duration,
        ),
        Effect("delay", "action delay in control steps", _steps),
        Effect("noise", "Gaussian sensor noise std per state component (one, or a:b:..)", _sigmas),
        Effect("quantisation", "encoder resolution of the angles, rad or Ndeg", _angle),
        Effect("faults", "probability per sample that an angle reading is faulty", _probability),
        Effect("fault_offset", "size of a faulty reading's jump, rad (default 1.5)", radians),
        Effect("fault_length", "consecutive samples a fault lasts (default 1)", _steps),
        Effect("fd_velocity", "velocities by finite differences of the measured angles", flag),
        Effect(
            "reward_from",
            "reward and termination from the true or the observed state",
            _choice("true", "observed"),
        ),
    ]
}
ENV_EFFECTS = {name for name, e in GENERIC_EFFECTS.items() if e.edit is None}


def effects_for(domain: str) -> dict[str, Effect]:
    """Every effect that applies to ``domain``: the shared ones and the domain's own."""
    from lrsel.domains import domain_of

    return {**GENERIC_EFFECTS, **{e.name: e for e in domain_of(domain).effects}}


def all_effects() -> dict[str, Effect]:
    """Every effect of every domain, each with the domains it applies to (for listings)."""
    from lrsel.domains import DOMAINS

    out = {k: replace(e, domains=tuple(DOMAINS)) for k, e in GENERIC_EFFECTS.items()}
    for name, d in DOMAINS.items():
        for e in d.effects:
            out[e.name] = replace(
                e, domains=(*out[e.name].domains, name) if e.name in out else (name,)
            )
    return out


def __getattr__(name: str):
    if name == "EFFECTS":  # every effect, built when first asked for (the domains import us)
        return all_effects()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@dataclass(frozen=True)
class ResolvedVariant:
    """A validated variant: its model edits and its environment options."""

    name: str
    effects: dict[str, Any]
    env_options: dict[str, Any] = field(default_factory=dict)
    domain: str = ""

    def edit(self, spec: mujoco.MjSpec) -> None:
        from lrsel.domains import domain_of

        domain = domain_of(self.domain)
        effects = effects_for(self.domain)
        for name, value in self.effects.items():
            effect = effects[name]
            if effect.edit is not None:
                effect.edit(spec, value, domain)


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
    effects = effects_for(task.domain)
    for effect_name, value in variant.effects.items():
        if effect_name not in effects:
            if effect_name in all_effects():
                raise UserError(f"effect {effect_name!r} does not apply to the {task.domain} task")
            raise unknown(f"effect in variant {variant.name!r}", effect_name, all_effects())
        parsed[effect_name] = effects[effect_name].parse(effect_name, value)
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
