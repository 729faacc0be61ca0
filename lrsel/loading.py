"""``load``: task spec + MJCF + variant → dm_control ``control.Environment``."""

from __future__ import annotations

import math

import mujoco
import numpy as np
from dm_control.mujoco import wrapper
from dm_control.rl import control

from lrsel.domains import PHYSICS
from lrsel.domains.task import SpecTask
from lrsel.errors import UserError
from lrsel.spec import TaskSpec, load_spec
from lrsel.variants import ResolvedVariant, resolve_variant
from lrsel.wrappers import DelayedActions, Sensors


def compile_model(task: TaskSpec, variant: ResolvedVariant) -> mujoco.MjModel:
    """The task's MJCF compiled through ``mujoco.MjSpec`` with the variant's model edits."""
    spec = mujoco.MjSpec.from_file(str(task.model))
    variant.edit(spec)
    try:
        return spec.compile()
    except ValueError as exc:
        reason = " ".join(str(exc).split())
        raise UserError(
            f"variant {variant.name!r} of {task.name} does not compile: {reason}"
        ) from None


def load(task: str, variant: str = "nominal", seed=None) -> control.Environment:
    """Build the dm_control environment of ``task`` under ``variant``.

    ``seed`` seeds the task's random state (used by stochastic variants); the nominal tasks
    are deterministic.
    """
    spec = load_spec(task)
    resolved = resolve_variant(spec, variant)
    physics = PHYSICS[spec.domain].from_model(wrapper.MjModel(compile_model(spec, resolved)))
    period = resolved.env_options.get("control_period", spec.control_period)
    dt = physics.model.opt.timestep
    steps = period / dt
    if round(steps) < 1 or abs(steps - round(steps)) > 1e-8 * steps:
        near = sorted({max(1, math.floor(steps)), max(1, math.ceil(steps))})
        raise UserError(
            f"control period {period:g} s is not a multiple of the {dt:g} s time step "
            f"(e.g. {' or '.join(f'{k * dt:g}' for k in near)})"
        )
    env = control.Environment(
        physics,
        SpecTask(spec, random=seed),
        time_limit=spec.time_limit,
        control_timestep=period,
        flat_observation=False,
    )
    return wrap_environment(env, spec, resolved.env_options, seed)


def wrap_environment(env, spec: TaskSpec, options: dict, seed) -> control.Environment:
    """Apply the timing and sensing effects (``lrsel.wrappers``); nominal is unwrapped."""
    if options.get("delay", 0) > 0:
        env = DelayedActions(env, options["delay"])
    sensing = {k: v for k, v in options.items() if k not in ("control_period", "delay")}
    if sensing:
        rng = np.random.default_rng(
            np.random.SeedSequence(seed).spawn(1)[0] if seed is not None else None
        )
        env = Sensors(env, spec, rng, **sensing)
    return env
