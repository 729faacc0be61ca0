"""The experiment loop: repetitions of an agent learning a task over trials.

``run_repetition`` runs one repetition in the calling process; ``lrsel.jobs`` runs many in
worker processes and ``lrsel.runs`` keeps their folders (``run_experiment`` does both).

Trials are numbered from 1 everywhere (CSV files, summaries, figures): trial k is the k-th
learning trial, and an evaluation "at trial k" ran after k learning trials.

Every learning trial's row (``ROW_COLUMNS``) holds, beside the return, the per-trial metrics
of THESIS-AC §0.6:

* ``reached_top`` (M3): 1 if the task's success region was reached at any step of the
  trial, without the hold time of the success test (pendulum: |θ| < 0.1 rad, the top; arm:
  both joints within 0.1 rad of the centre, the goal); empty for a task without one;
* ``swings`` (M5): the domain's swing count on the trial's own trajectory
  (``Domain.swings``; pendulum: 1 + reversals of ω before |θ| < 0.3 rad), empty where the
  pendulum never came near the top or the domain has no notion of swings (the arm);
* ``actor_updates`` (M7): how many actor updates the agent made in the trial (the increment
  of its cumulative ``actor_updates`` counter; 0 for agents without an actor);
* ``diverged`` (M6): 1 from the trial on which the repetition is seen to diverge: the actor
  parameters ϑ (``Agent.actor_parameters``) hold NaN or ±inf or exceed 10³ in magnitude, or
  the return stayed below the zero-action return of its start for ``DIVERGENCE_TRIALS``
  consecutive trials after trial ``DIVERGENCE_AFTER``. M6's NaN in the critic weights w
  is not tested on its own: it reaches ϑ at the next actor update, and the action at once
  (the repetition then fails with ``RepetitionFailed``, which names the array).

Greedy evaluation (``RunConfig.eval_trials`` > 0): after every ``eval_every`` learning
trials and after the last one, the agent's greedy policy (``Agent.greedy_action``, which has
no side effects and draws no random number) runs ``eval_trials`` trials on an environment of
its own, rebuilt for every evaluation from the repetition's evaluation seed. The learning
trials, the agent and its random stream are not touched, so the learning curve is bit for
bit the one of a run without evaluation.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from dm_control.rl.control import PhysicsError

from lrsel.agents import agent_class
from lrsel.domains import domain_of
from lrsel.errors import RepetitionFailed, UserError
from lrsel.loading import load
from lrsel.records import machine_description, package_versions
from lrsel.spec import load_spec
from lrsel.threads import single_threaded_blas
from lrsel.variants import EFFECTS, describe_variant, resolve_variant

IDENTITY_COLUMNS = ("task", "variant", "agent", "rep", "seed")
"""What every CSV row lrsel writes says about where it comes from (``identity``)."""
ROW_COLUMNS = (
    "trial", "return", "discounted_return", "steps", "terminated", "success", "wall_s",
    "reached_top", "swings", "actor_updates", "diverged",
)  # fmt: skip
"""The fields of a learning row as ``run_repetition`` returns it (returns in the task's
reward units, ``wall_s`` in seconds of wall time)."""
CSV_COLUMNS = ROW_COLUMNS + IDENTITY_COLUMNS
"""The columns of ``rep-RRR.csv``: a row and the identity of its repetition."""
EVAL_ROW_COLUMNS = (
    "trial", "eval_trial", "return", "discounted_return", "steps", "terminated", "success",
    "reached_top", "swings",
)  # fmt: skip
"""A greedy evaluation trial: ``trial`` the learning trials completed before it,
``eval_trial`` its number (from 1) within that evaluation; ``reached_top`` and ``swings`` as
in a learning row (M5's swing count is defined on the greedy rollout)."""
EVAL_CSV_COLUMNS = EVAL_ROW_COLUMNS + IDENTITY_COLUMNS
"""The columns of ``eval-RRR.csv``."""
DEFAULT_EVAL_TRIALS = 4
"""Greedy trials after learning that ``lrsel run`` makes by default (the arm's four starts)."""
DIVERGENCE_PARAM_LIMIT = 1e3
DIVERGENCE_AFTER = 50
DIVERGENCE_TRIALS = 10


@dataclass(frozen=True)
class RunConfig:
    """What one run is: task, variant, agent with its resolved parameters, trials, seed.

    ``eval_trials`` > 0 adds greedy evaluations of that many trials after the last learning
    trial and, with ``eval_every`` = N > 0, after every N learning trials (see the module
    docstring); 0 (the default) evaluates nothing."""

    task: str
    agent: str
    params: dict[str, Any]
    variant: str = "nominal"
    trials: int = 10
    reps: int = 1
    seed: int = 0
    eval_every: int = 0
    eval_trials: int = 0

    def evaluation_points(self) -> list[int]:
        """The learning trials completed at each greedy evaluation, in order."""
        if self.eval_trials <= 0:
            return []
        every = range(self.eval_every, self.trials, self.eval_every) if self.eval_every > 0 else ()
        return [*every, self.trials]


def identity(config: RunConfig, rep: int) -> tuple:
    """The ``IDENTITY_COLUMNS`` values of repetition ``rep``: task name, variant, agent,
    repetition and the run's seed."""
    return (load_spec(config.task).name, config.variant, config.agent, rep, config.seed)


def has_greedy_action(agent: str | type) -> bool:
    """Whether the agent (a registered name, or a class) defines a greedy action (greedy
    evaluation needs one)."""
    from lrsel.agents.base import Agent

    cls = agent_class(agent) if isinstance(agent, str) else agent
    return cls.greedy_action is not Agent.greedy_action


def repetition_seed(seed: int, rep: int) -> np.random.SeedSequence:
    """Repetition ``rep``'s ``SeedSequence``: ``SeedSequence(seed).spawn(n)[rep]`` for every
    n > rep, so a repetition's results do not depend on how many repetitions a run has."""
    return np.random.SeedSequence(seed, spawn_key=(rep,))


def evaluation_seed(config: RunConfig, rep: int) -> int:
    """The seed of repetition ``rep``'s greedy-evaluation environment:
    ``SeedSequence(seed, spawn_key=(rep, 2))``, a third child beside the learning
    environment's and the agent's, so it draws from neither."""
    seq = np.random.SeedSequence(config.seed, spawn_key=(rep, 2))
    return int(seq.generate_state(1)[0])


def new_agent(config: RunConfig, rep: int):
    """The fresh agent of repetition ``rep``, seeded from its ``SeedSequence``."""
    spec = load_spec(config.task)
    agent_seq = repetition_seed(config.seed, rep).spawn(2)[1]
    agent = agent_class(config.agent)(spec, config.params, np.random.default_rng(agent_seq))
    agent.bind_variant(variant_effects(config))
    return agent


def variant_effects(config: RunConfig) -> dict[str, Any]:
    """The parsed effects of the run's variant (what ``Agent.bind_variant`` receives)."""
    return resolve_variant(load_spec(config.task), config.variant).effects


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


@dataclass
class Repetition:
    """What one repetition produced: one learning row per trial (``ROW_COLUMNS``) and the
    greedy evaluation rows (``EVAL_ROW_COLUMNS``; empty without evaluation)."""

    rows: list[tuple]
    evaluations: list[tuple]


def run_repetition(
    config: RunConfig,
    rep: int,
    on_trial=None,
    observer: RunObserver | None = None,
    agent=None,
) -> list[tuple]:
    """Run repetition ``rep`` of ``config``; return one row per trial (``ROW_COLUMNS``).
    The learning part of ``repetition``, which this calls (with its evaluations, if
    ``config`` asks for them)."""
    return repetition(config, rep, on_trial, observer, agent).rows


@single_threaded_blas
def repetition(
    config: RunConfig,
    rep: int,
    on_trial=None,
    observer: RunObserver | None = None,
    agent=None,
) -> Repetition:
    """Run repetition ``rep`` of ``config``: its learning trials and greedy evaluations.

    ``on_trial()`` is called after every learning trial (progress reporting); ``observer``
    receives every learning trial's ``TrialRecord`` (step buffers are only kept when there
    is one). ``agent`` runs a given agent (e.g. a trained one in greedy mode) instead of a
    new one.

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
    states = np.empty((max_steps + 1, n))  # s(0) .. s(T)
    if observer is not None:
        nq = env.physics.model.nq
        obs_buf, act_buf = np.empty((max_steps, n)), np.empty((max_steps, m))
        greedy_buf, rew_buf = np.empty((max_steps, m)), np.empty(max_steps)
        qpos_buf = np.empty((max_steps, nq))
        observer.start(config, rep, env, agent)

    swings = domain_of(spec.domain).swings
    points = set(config.evaluation_points()) if has_greedy_action(type(agent)) else set()
    divergence = Divergence(config, agent)
    rows, evaluations = [], []
    trial = k = 0
    expected = set(nonfinite_parts(agent))  # infinite bounds, distances... on purpose
    try:
        for trial in range(config.trials):
            t0 = time.perf_counter()
            k = 0
            updates = int(agent.actor_updates)
            ts = env.reset()
            s = ts.observation["state"]
            s0 = env.task.last_state.copy()
            states[0] = s0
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
                states[k + 1] = env.task.last_state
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
            trajectory = states[1 : k + 1]
            success = trial_success(trajectory, spec, steps_held) and not terminal
            wall = round(time.perf_counter() - t0, 6)
            top = reached_success_region(trajectory, spec)
            n_swings = None if swings is None else swings(states[: k + 1])
            row = (
                trial + 1, ret, disc_ret, k, int(terminal), int(success), wall,
                "" if top is None else int(top), "" if n_swings is None else n_swings,
                int(agent.actor_updates) - updates, int(divergence.update(trial, ret)),
            )  # fmt: skip
            rows.append(row)
            if observer is not None:
                record = TrialRecord(
                    trial, s0, states[1 : k + 1].copy(), obs_buf[:k].copy(), act_buf[:k].copy(),
                    greedy_buf[:k].copy(), rew_buf[:k].copy(), qpos_buf[:k].copy(), row,
                )  # fmt: skip
                observer.end_trial(record, env, agent)
            if on_trial is not None:
                on_trial()
            if trial + 1 in points:
                evaluations += greedy_evaluation(config, rep, agent, trial + 1)
    except (RepetitionFailed, UserError):
        raise
    except (ArithmeticError, ValueError) as exc:  # numpy.linalg.LinAlgError is a ValueError
        what = f"the agent failed ({type(exc).__name__}: {exc})"
        raise RepetitionFailed(failure_line(config, rep, trial, k, "agent", what)) from exc
    finally:
        if observer is not None:
            observer.close()
    return Repetition(rows, evaluations)


def reached_success_region(states: np.ndarray, spec) -> bool | None:
    """Whether any state of ``states`` (rows) lies in the task's success region (every
    ``spec.success`` component below its tolerance), the hold time ignored; ``None`` for a
    task without a success test."""
    if spec.success is None:
        return None
    if len(states) == 0:
        return False
    idx = list(spec.success.state_index)
    return bool(np.any(np.all(np.abs(states[:, idx]) < spec.success.tolerance, axis=1)))


class Divergence:
    """The divergence test M6 of THESIS-AC §0.6, trial by trial (see the module docstring).
    Once diverged, a repetition stays diverged. The zero-action returns (one zero-action
    trial per start, on an environment of its own) are computed at the first trial after
    ``DIVERGENCE_AFTER``, in short runs never."""

    def __init__(self, config: RunConfig, agent) -> None:
        self.config, self.agent = config, agent
        self.diverged = False
        self.below = 0  # consecutive trials after DIVERGENCE_AFTER below the zero return
        self._zero: np.ndarray | None = None

    def update(self, trial: int, ret: float) -> bool:
        """``trial``: the 0-based index of the trial just ended, ``ret`` its return."""
        if self.diverged:
            return True
        theta = self.agent.actor_parameters()
        if theta is not None:
            theta = np.asarray(theta, dtype=float)
            if theta.size and (
                not np.isfinite(theta).all() or np.abs(theta).max() > DIVERGENCE_PARAM_LIMIT
            ):
                self.diverged = True
        if trial + 1 > DIVERGENCE_AFTER:
            if self._zero is None:
                self._zero = zero_action_returns(self.config.task, self.config.variant)
            below = ret < self._zero[trial % len(self._zero)]
            self.below = self.below + 1 if below else 0
            self.diverged |= self.below >= DIVERGENCE_TRIALS
        return self.diverged


@cache
def zero_action_returns(task: str, variant: str) -> np.ndarray:
    """The return of the zero action from each start of the task's start cycle, under
    ``variant`` (its environment seeded with 0), reward units."""
    spec = load_spec(task)
    env = load(task, variant, seed=0)
    zero = np.zeros(spec.action_dim)
    out = []
    for _ in range(len(spec.initial_states)):
        ts = env.reset()
        ret = 0.0
        while not ts.last():
            ts = env.step(zero)
            ret += ts.reward
        out.append(ret)
    return np.array(out)


def greedy_evaluation(config: RunConfig, rep: int, agent, learned: int) -> list[tuple]:
    """``config.eval_trials`` trials of the agent's greedy policy on a fresh environment
    seeded with ``evaluation_seed``: rows of ``EVAL_ROW_COLUMNS`` at trial ``learned``.
    Only ``agent.greedy_action`` is called: nothing the agent learned or draws changes."""
    spec = load_spec(config.task)
    env = load(config.task, config.variant, seed=evaluation_seed(config, rep))
    gamma = spec.discount
    steps_held = int(round(spec.success.hold_time / env.control_timestep())) if spec.success else 0
    states = np.empty((trial_steps(spec.time_limit, env) + 1, spec.state_dim))  # s(0)..s(T)
    swings = domain_of(spec.domain).swings
    rows = []
    for j in range(config.eval_trials):
        ts = env.reset()
        s = ts.observation["state"]
        states[0] = env.task.last_state
        ret = disc_ret = 0.0
        discount, k = 1.0, 0
        while True:
            a = agent.greedy_action(s)
            where = f"greedy evaluation {j + 1} after trial {learned}"
            if not np.isfinite(a).all():
                what = f"the greedy action is {np.asarray(a).tolist()}"
                raise RepetitionFailed(failure_line(config, rep, learned, k, "agent", what, where))
            try:
                ts = env.step(a)
            except PhysicsError as exc:
                what = _mujoco_warning(exc)
                raise RepetitionFailed(
                    failure_line(config, rep, learned, k, "physics", what, where)
                ) from None
            ret += ts.reward
            disc_ret += discount * ts.reward
            discount *= gamma
            states[k + 1] = env.task.last_state
            k += 1
            s = ts.observation["state"]
            if ts.last():
                break
        terminal = ts.discount == 0.0
        success = trial_success(states[1 : k + 1], spec, steps_held) and not terminal
        top = reached_success_region(states[1 : k + 1], spec)
        n_swings = None if swings is None else swings(states[: k + 1])
        rows.append((
            learned, j + 1, ret, disc_ret, k, int(terminal), int(success),
            "" if top is None else int(top), "" if n_swings is None else n_swings,
        ))  # fmt: skip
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


def failure_line(
    config: RunConfig, rep: int, trial: int, step: int, source: str, what: str, where: str = ""
):
    """``repetition R, trial T, step K: WHAT; likely cause: ...`` (``trial`` the 0-based
    index, printed from 1; ``where`` replaces "trial T"). For ``source`` "physics"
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
    where = where or f"trial {trial + 1}"
    return f"repetition {rep}, {where}, step {step}: {what}; likely cause: {cause}"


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
    return write_summary(run)  # it reads the failures from the run folder


def normalised_returns(returns: np.ndarray, ref: dict) -> np.ndarray:
    """(R − R_zero)/(R_opt − R_zero) of returns (reps, trials); column k (from 0) is scored
    against start k mod n."""
    per = ref["per_start"]
    opt, zero = np.array(per["optimum_return"]), np.array(per["zero_return"])
    k = np.arange(returns.shape[-1]) % len(opt)
    return (returns - zero[k]) / (opt[k] - zero[k])


def reference_or_reason(task: str, variant: str) -> tuple[dict | None, str | None]:
    """The optimal-control reference summary of (task, variant) and ``None``, or ``None``
    and why there is none (with the command that computes it)."""
    from lrsel.reference.compute import cached_reference

    ref = cached_reference(task, variant)
    if ref is not None:
        return ref, None
    hint = f"lrsel reference {task} --variant {variant}"
    return None, f"no reference for {task} under variant {variant}: compute one with '{hint}'"


def _finite_or_reason(value: float, reason: str | None) -> tuple[float | None, str | None]:
    if reason is not None:
        return None, reason
    if not math.isfinite(value):
        return None, "the reference's optimum equals its zero-action return (no scale)"
    return value, None


def normalised_summary(reps: dict[str, np.ndarray], config: RunConfig) -> dict[str, Any]:
    """Scores (R − R_zero)/(R_opt − R_zero) per trial (mean over repetitions) and of the
    final return, against the optimal-control reference of (task, variant) (shipped for the
    nominal tasks, else the user's cache); trial k (from 1) is scored against start
    (k − 1) mod (number of starts). ``final_normalised_score`` is a number, or ``None``
    with ``normalised_score_reason`` saying why (no reference: how to compute one)."""
    ref, reason = reference_or_reason(config.task, config.variant)
    if ref is None:
        return {
            "reference": None,
            "final_normalised_score": None,
            "normalised_score_reason": reason,
            "normalised_score_per_trial": None,
        }
    with np.errstate(divide="ignore", invalid="ignore"):
        score = normalised_returns(reps["return"], ref)
    tail = max(1, int(round(0.1 * score.shape[1])))
    final, reason = _finite_or_reason(float(score[:, -tail:].mean()), None)
    return {
        "reference": {"optimum_return": ref["optimum_return"], "zero_return": ref["zero_return"]},
        "final_normalised_score": final,
        "normalised_score_reason": reason,
        "normalised_score_per_trial": score.mean(axis=0).round(6).tolist(),
    }


def greedy_summary(evaluations: np.ndarray, config: RunConfig) -> dict[str, Any]:
    """What the greedy evaluations say (``evaluations``: structured rows of
    ``EVAL_ROW_COLUMNS`` of all aggregated repetitions, with a ``rep`` field).

    Of the last evaluation (after the last learning trial): ``greedy_return``, the mean
    over repetitions of each repetition's mean greedy return, with its 95 % t interval
    (``None`` for one repetition); ``greedy_normalised_score`` (evaluation trial j from 1
    against start (j − 1) mod n; a number, or ``None`` with ``greedy_score_reason``);
    ``greedy_success_rate``. And ``greedy_curve``: the mean greedy return at every
    evaluation point."""
    from lrsel.analysis import mean_ci

    if evaluations is None or len(evaluations) == 0:
        reason = (
            "no greedy evaluation (eval_trials = 0)"
            if config.eval_trials <= 0
            else f"agent {config.agent} has no greedy action"
        )
        return {
            "greedy_return": None, "greedy_return_ci95": [None, None],
            "greedy_normalised_score": None, "greedy_score_reason": reason,
            "greedy_success_rate": None, "greedy_trials": 0, "greedy_curve": None,
        }  # fmt: skip
    last = evaluations[evaluations["trial"] == evaluations["trial"].max()]
    reps = np.unique(last["rep"])
    per_rep = np.array([last["return"][last["rep"] == r] for r in reps])  # (reps, eval trials)
    _, lo, hi = mean_ci(per_rep.mean(axis=1, keepdims=True))
    ref, reason = reference_or_reason(config.task, config.variant)
    score = None
    if ref is not None:
        with np.errstate(divide="ignore", invalid="ignore"):
            score = float(normalised_returns(per_rep, ref).mean())
    score, reason = _finite_or_reason(score if score is not None else math.nan, reason)
    points = np.unique(evaluations["trial"])
    curve = [float(evaluations["return"][evaluations["trial"] == t].mean()) for t in points]
    return {
        "greedy_return": float(per_rep.mean()),
        "greedy_return_ci95": [float(lo[0]), float(hi[0])],
        "greedy_normalised_score": score,
        "greedy_score_reason": reason,
        "greedy_success_rate": float(last["success"].mean()),
        "greedy_trials": int(per_rep.shape[1]),
        "greedy_curve": {"trial": points.astype(int).tolist(), "return": curve},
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
        "evaluation": {"every": config.eval_every, "trials": config.eval_trials},
        "seed_derivation": "SeedSequence(seed, spawn_key=(rep,)).spawn(2) -> (environment, "
        "agent); greedy evaluations: SeedSequence(seed, spawn_key=(rep, 2))",
        "versions": package_versions(),
        "machine": machine_description(),
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
