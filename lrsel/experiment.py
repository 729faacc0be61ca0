"""The experiment loop: repetitions of an agent learning a task over trials.

``run_repetition`` runs one repetition in the calling process; ``lrsel.jobs`` runs many in
worker processes and ``lrsel.runs`` keeps their folders (``run_experiment`` does both).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from dm_control.rl.control import PhysicsError

from lrsel.agents import agent_class
from lrsel.errors import RepetitionFailed, UserError
from lrsel.loading import load
from lrsel.records import package_versions
from lrsel.spec import load_spec
from lrsel.threads import single_threaded_blas
from lrsel.variants import EFFECTS, describe_variant

CSV_COLUMNS = ("trial", "return", "discounted_return", "steps", "terminated", "success", "wall_s")


@dataclass(frozen=True)
class RunConfig:
    """What one run is: task, variant, agent with its resolved parameters, trials, seed."""

    task: str
    agent: str
    params: dict[str, Any]
    variant: str = "nominal"
    trials: int = 10
    reps: int = 1
    seed: int = 0


def repetition_seed(seed: int, rep: int) -> np.random.SeedSequence:
    """Repetition ``rep``'s ``SeedSequence``: ``SeedSequence(seed).spawn(n)[rep]`` for every
    n > rep, so a repetition's results do not depend on how many repetitions a run has."""
    return np.random.SeedSequence(seed, spawn_key=(rep,))


def new_agent(config: RunConfig, rep: int):
    """The fresh agent of repetition ``rep``, seeded from its ``SeedSequence``."""
    spec = load_spec(config.task)
    agent_seq = repetition_seed(config.seed, rep).spawn(2)[1]
    return agent_class(config.agent)(spec, config.params, np.random.default_rng(agent_seq))


def trial_steps(time_limit: float, env) -> int:
    """Control steps in one trial: dm_control ends a trial at the first step count k with
    k >= time_limit / control_timestep, that is ⌈time_limit / control_timestep⌉ (computed
    from the same floating-point numbers as dm_control, so the two always agree)."""
    return math.ceil(time_limit / env.control_timestep())


def trial_success(states: np.ndarray, spec, steps_held: int) -> bool:
    """The task's success test on a trial's state trajectory (rows: s(1)..s(T))."""
    if spec.success is None or len(states) == 0:
        return False
    idx = list(spec.success.state_index)
    tail = states[-max(1, steps_held) :, idx]
    return bool(np.all(np.abs(tail) < spec.success.tolerance))


@dataclass
class TrialRecord:
    """What one trial did, step by step, for observers (e.g. the rerun stream).

    Arrays have one row per control step k = 0 .. steps−1: ``states`` the true task state
    s(k+1) after the step, ``observations`` what the agent saw, ``actions`` the actions the
    environment applied (clipped), ``greedy_actions`` the agent's action before exploration
    (NaN if the agent has none), ``rewards`` r(k+1), ``qpos`` the full MuJoCo positions.
    ``start_state`` is s(0).
    """

    trial: int
    start_state: np.ndarray
    states: np.ndarray
    observations: np.ndarray
    actions: np.ndarray
    greedy_actions: np.ndarray
    rewards: np.ndarray
    qpos: np.ndarray
    row: tuple


class RunObserver:
    """Receives a repetition as it runs. Override what you need; the runner calls
    ``start`` once, ``end_trial`` after every trial, ``close`` at the end (also on errors)."""

    def start(self, config: RunConfig, rep: int, env, agent) -> None: ...

    def end_trial(self, record: TrialRecord, env, agent) -> None: ...

    def close(self) -> None: ...


@single_threaded_blas
def run_repetition(
    config: RunConfig,
    rep: int,
    on_trial=None,
    observer: RunObserver | None = None,
    agent=None,
) -> list[tuple]:
    """Run repetition ``rep`` of ``config``; return one CSV row per trial (``CSV_COLUMNS``).

    ``on_trial()`` is called after every trial (progress reporting); ``observer`` receives
    every trial's ``TrialRecord`` (step buffers are only kept when there is one). ``agent``
    runs a given agent (e.g. a trained one in greedy mode) instead of a new one.

    An unstable physics step, a non-finite action or reward, or a numerical error inside the
    agent raises ``RepetitionFailed``: one line naming repetition, trial, step and the
    likely cause.
    """
    spec = load_spec(config.task)
    env_seq = repetition_seed(config.seed, rep).spawn(2)[0]
    env = load(config.task, config.variant, seed=int(env_seq.generate_state(1)[0]))
    if agent is None:
        agent = new_agent(config, rep)
    gamma = spec.discount
    period = env.control_timestep()
    steps_held = int(round(spec.success.hold_time / period)) if spec.success else 0
    max_steps = trial_steps(spec.time_limit, env)
    n, m = spec.state_dim, spec.action_dim
    states = np.empty((max_steps, n))
    if observer is not None:
        nq = env.physics.model.nq
        obs_buf, act_buf = np.empty((max_steps, n)), np.empty((max_steps, m))
        greedy_buf, rew_buf = np.empty((max_steps, m)), np.empty(max_steps)
        qpos_buf = np.empty((max_steps, nq))
        observer.start(config, rep, env, agent)

    rows = []
    trial = k = 0
    expected = set(nonfinite_parts(agent))  # infinite bounds, distances... on purpose
    try:
        for trial in range(config.trials):
            t0 = time.perf_counter()
            k = 0
            ts = env.reset()
            s = ts.observation["state"]
            s0 = env.task.last_state.copy()
            agent.begin_trial(s)
            ret = disc_ret = 0.0
            discount = 1.0
            while True:
                a = agent.act(s)
                if not np.isfinite(a).all():
                    raise RepetitionFailed(
                        failure_line(
                            config, rep, trial, k, "agent", _nonfinite_action(a, agent, expected)
                        )
                    )
                try:
                    ts = env.step(a)
                except PhysicsError as exc:
                    what = _mujoco_warning(exc)
                    raise RepetitionFailed(
                        failure_line(config, rep, trial, k, "physics", what)
                    ) from None
                if not math.isfinite(ts.reward):
                    what = f"the reward is {ts.reward} (the state is not finite)"
                    raise RepetitionFailed(failure_line(config, rep, trial, k, "physics", what))
                s_next = ts.observation["state"]
                terminal = ts.last() and ts.discount == 0.0
                agent.observe(s, a, ts.reward, s_next, terminal)
                ret += ts.reward
                disc_ret += discount * ts.reward
                discount *= gamma
                states[k] = env.task.last_state
                if observer is not None:
                    obs_buf[k], act_buf[k], rew_buf[k] = s_next, env.task.applied_action, ts.reward
                    g = agent.last_greedy_action
                    greedy_buf[k] = np.nan if g is None else g
                    qpos_buf[k] = env.physics.data.qpos
                k += 1
                s = s_next
                if ts.last():
                    break
            agent.end_trial()
            success = trial_success(states[:k], spec, steps_held) and not terminal
            wall = round(time.perf_counter() - t0, 6)
            row = (trial, ret, disc_ret, k, int(terminal), int(success), wall)
            rows.append(row)
            if observer is not None:
                record = TrialRecord(
                    trial, s0, states[:k].copy(), obs_buf[:k].copy(), act_buf[:k].copy(),
                    greedy_buf[:k].copy(), rew_buf[:k].copy(), qpos_buf[:k].copy(), row,
                )  # fmt: skip
                observer.end_trial(record, env, agent)
            if on_trial is not None:
                on_trial()
    except (RepetitionFailed, UserError):
        raise
    except (ArithmeticError, ValueError) as exc:  # numpy.linalg.LinAlgError is a ValueError
        what = f"the agent failed ({type(exc).__name__}: {exc})"
        raise RepetitionFailed(failure_line(config, rep, trial, k, "agent", what)) from exc
    finally:
        if observer is not None:
            observer.close()
    return rows


def _mujoco_warning(exc: PhysicsError) -> str:
    reason = str(exc).replace("Physics state is invalid. Warning(s) raised: ", "")
    return f"the physics became unstable (MuJoCo {reason})"


def _nonfinite_action(a, agent, nonfinite_at_start: set[str]) -> str:
    where = [p for p in nonfinite_parts(agent) if p not in nonfinite_at_start]
    inside = f"; non-finite now: {', '.join(where[:3])}" if where else ""
    return f"the agent's action is {np.asarray(a).tolist()}{inside}"


def nonfinite_parts(obj, prefix: str = "", depth: int = 3) -> list[str]:
    """Dotted names of the float arrays inside an agent (and its critic, model, ...: objects
    of lrsel classes, ``depth`` levels down) that hold NaN or ±inf."""
    found = []
    for name, value in vars(obj).items():
        path = f"{prefix}{name}"
        if isinstance(value, np.ndarray) and value.dtype.kind == "f":
            if not np.isfinite(value).all():
                found.append(path)
        elif (
            depth > 0 and hasattr(value, "__dict__") and type(value).__module__.startswith("lrsel")
        ):
            found += nonfinite_parts(value, f"{path}.", depth - 1)
    return found


def failure_line(config: RunConfig, rep: int, trial: int, step: int, source: str, what: str):
    """``repetition R, trial T, step K: WHAT; likely cause: ...``. For ``source`` "physics"
    the suspects are the variant's effects, then the agent parameters changed from their
    defaults; for "agent" the changed parameters, else the effects."""
    spec = load_spec(config.task)
    effects = describe_variant(spec, config.variant)["effects"]
    named_effects = [f"effect {k}={v} ({EFFECTS[k].description})" for k, v in effects.items()]
    cls = agent_class(config.agent)
    defaults = cls.resolve_params(spec)
    named_params = [
        f"--set {k}={_text(v)} ({cls.params[k].doc})"
        for k, v in config.params.items()
        if k in cls.params and v != defaults.get(k)
    ]
    suspects = named_effects + named_params if source == "physics" else named_params
    suspects = suspects or named_effects
    cause = "; ".join(suspects) or (
        f"nothing is changed from the nominal {config.task} and the agent's defaults "
        "(please report it)"
    )
    return f"repetition {rep}, trial {trial}, step {step}: {what}; likely cause: {cause}"


def _text(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def run_experiment(
    config: RunConfig,
    out: Path,
    workers: int | None = None,
    progress: bool = True,
    observer_factory=None,
    observer_rep: int = 0,
    save_agents: bool = False,
) -> dict[str, Any]:
    """Run (or continue) all repetitions of ``config`` in ``out`` on worker processes
    (default: all cores) with ``lrsel.jobs``, then write ``aggregate.csv`` and
    ``summary.json``; return the summary (``failed_repetitions`` lists failures).
    ``save_agents`` keeps each repetition's final agent as ``out/rep-RRR.agent``.

    ``observer_factory``, a picklable callable without arguments (e.g. a ``functools.partial``
    of a class), builds a ``RunObserver`` inside the worker of repetition ``observer_rep``
    only (e.g. the rerun stream). Raises ``lrsel.jobs.Interrupted`` on SIGINT/SIGTERM, with
    the finished repetitions kept; running it again continues."""
    from lrsel.jobs import Job, JobRunner
    from lrsel.runs import Run, write_summary

    run = Run(config, Path(out), "learn-save-agent" if save_agents else "learn")
    jobs = [
        Job(run, rep, observer_factory if rep == observer_rep else None)
        for rep in range(config.reps)
    ]
    JobRunner(workers, progress, desc=config.agent).run(jobs)
    return write_summary(run)  # the failures are in the run folder (write_failure)


def normalised_returns(returns: np.ndarray, ref: dict) -> np.ndarray:
    """(R − R_zero)/(R_opt − R_zero) of returns (reps, trials); trial k uses start k mod n."""
    per = ref["per_start"]
    opt, zero = np.array(per["optimum_return"]), np.array(per["zero_return"])
    k = np.arange(returns.shape[-1]) % len(opt)
    return (returns - zero[k]) / (opt[k] - zero[k])


def normalised_summary(reps: dict[str, np.ndarray], config: RunConfig) -> dict[str, Any]:
    """Scores (R − R_zero)/(R_opt − R_zero) per trial (mean over repetitions) and of the
    final return, against the cached optimal-control reference of (task, variant); trial k
    is scored against start k mod (number of starts). Without a cached reference the
    summary says how to compute one (``lrsel reference TASK``; it takes minutes)."""
    from lrsel.reference.compute import cached_reference

    ref = cached_reference(config.task, config.variant)
    if ref is None:
        hint = f"lrsel reference {config.task} --variant {config.variant}"
        return {"normalised": f"no reference cached: run '{hint}'"}
    score = normalised_returns(reps["return"], ref)
    tail = max(1, int(round(0.1 * score.shape[1])))
    return {
        "reference": {"optimum_return": ref["optimum_return"], "zero_return": ref["zero_return"]},
        "final_normalised_score": float(score[:, -tail:].mean()),
        "normalised_score_per_trial": score.mean(axis=0).round(6).tolist(),
    }


def run_config_record(config: RunConfig, rep: int) -> dict[str, Any]:
    """The full resolved configuration of one repetition, for its JSON file."""
    spec = load_spec(config.task)
    return {
        "task": spec.to_dict(),
        "variant": describe_variant(spec, config.variant),
        "agent": {"name": config.agent, "params": config.params},
        "trials": config.trials,
        "reps": config.reps,
        "rep": rep,
        "seed": config.seed,
        "seed_derivation": "SeedSequence(seed, spawn_key=(rep,)).spawn(2) -> (environment, agent)",
        "versions": package_versions(),
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
