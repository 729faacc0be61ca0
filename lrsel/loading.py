"""``load``: task spec + MJCF + variant → dm_control ``control.Environment``."""

from __future__ import annotations

import math
from xml.etree import ElementTree

import mujoco
import numpy as np
from dm_control.mujoco import wrapper
from dm_control.rl import control

from lrsel.domains import PHYSICS
from lrsel.domains.task import SpecTask
from lrsel.errors import UserError
from lrsel.seeding import Seed, random_streams
from lrsel.spec import TaskSpec, load_spec
from lrsel.variants import ResolvedVariant, resolve_variant
from lrsel.wrappers import DelayedActions, Sensors


def model_spec(task: TaskSpec, variant: ResolvedVariant) -> mujoco.MjSpec:
    """The task's MJCF as a ``mujoco.MjSpec`` with the variant's model edits."""
    spec = mujoco.MjSpec.from_file(str(task.model))
    variant.edit(spec)
    return spec


def compile_model(task: TaskSpec, variant: ResolvedVariant) -> mujoco.MjModel:
    """The task's MJCF compiled through ``mujoco.MjSpec`` with the variant's model edits; a
    variant that does not compile is a one-line ``UserError``."""
    try:
        return model_spec(task, variant).compile()
    except ValueError as exc:
        reason = " ".join(str(exc).split())
        raise UserError(
            f"variant {variant.name!r} of {task.name} does not compile: {reason}"
        ) from None


def discard_visuals(spec: mujoco.MjSpec) -> mujoco.MjSpec:
    """Remove, in place, what only rendering reads: MuJoCo's ``discard_visual`` (materials,
    textures, geoms that collide with nothing), then cameras and lights. The compiled
    result steps exactly as the full model (tests/test_models_visual.py)."""
    spec.discard_visual()
    for element in [*spec.cameras, *spec.lights]:
        spec.delete(element)
    return spec


def physics_xml(spec: mujoco.MjSpec) -> str:
    """The MJCF of ``spec`` without its visual elements (``discard_visuals``) and without
    the ``<visual>`` rendering settings: what the dynamics depend on, for fingerprints.
    Works on a copy; ``spec`` is left as it is."""
    root = ElementTree.fromstring(discard_visuals(spec.copy()).to_xml())
    for element in root.findall("visual"):
        root.remove(element)
    return ElementTree.tostring(root, encoding="unicode")


def load(task: str, variant: str = "nominal", seed: Seed = None) -> control.Environment:
    """Build the dm_control environment of ``task`` under ``variant``.

    ``seed`` (an int, a ``numpy.random.Generator``, a ``RandomState`` or None) seeds the
    task's random state and the sensor noise and faults of stochastic variants
    (``lrsel.seeding.random_streams``); the nominal tasks are deterministic.
    """
    task_random, sensor_rng = random_streams(seed)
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
    if period < dt or abs(steps - round(steps)) > 1e-8:
        # accepted (within 1e-8 relative) but outside dm_control's checks (at least one
        # step, within 1e-8 absolute of a multiple): hand it the exact multiple
        period = round(steps) * dt
    env = control.Environment(
        physics,
        SpecTask(spec, random=task_random),
        time_limit=spec.time_limit,
        control_timestep=period,
        flat_observation=False,
    )
    return wrap_environment(env, spec, resolved.env_options, sensor_rng)


def wrap_environment(
    env, spec: TaskSpec, options: dict, rng: np.random.Generator
) -> control.Environment:
    """Apply the timing and sensing effects (``lrsel.wrappers``; the sensors draw from
    ``rng``); nominal is unwrapped."""
    if options.get("delay", 0) > 0:
        env = DelayedActions(env, options["delay"])
    sensing = {k: v for k, v in options.items() if k not in ("control_period", "delay")}
    if sensing:
        env = Sensors(env, spec, rng, **sensing)
    return env
