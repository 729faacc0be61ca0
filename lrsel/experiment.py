"""The experiment loop: repetitions of an agent learning a task over trials."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lrsel.agents import agent_class
from lrsel.analysis import AGGREGATE_COLUMNS, aggregate, learning_summary, read_repetitions
from lrsel.loading import load
from lrsel.records import package_versions, write_csv, write_json
from lrsel.spec import load_spec
from lrsel.variants import describe_variant, resolve_variant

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


def repetition_seeds(seed: int, reps: int) -> list[np.random.SeedSequence]:
    """One independent ``SeedSequence`` per repetition, derived from the run's ``seed``."""
    return np.random.SeedSequence(seed).spawn(reps)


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


def run_repetition(
    config: RunConfig,
    rep: int,
    on_trial=None,
    observer: RunObserver | None = None,
    agent=None,
    save_agent: Path | None = None,
) -> list[tuple]:
    """Run repetition ``rep`` of ``config``; return one CSV row per trial (``CSV_COLUMNS``).

    ``on_trial()`` is called after every trial (progress reporting); ``observer`` receives
    every trial's ``TrialRecord`` (step buffers are only kept when there is one). ``agent``
    runs a given agent (e.g. a trained one in greedy mode) instead of a new one.
    ``save_agent``: a file to which the agent is saved after the last trial.
    """
    spec = load_spec(config.task)
    env_seq, agent_seq = repetition_seeds(config.seed, config.reps)[rep].spawn(2)
    env = load(config.task, config.variant, seed=int(env_seq.generate_state(1)[0]))
    if agent is None:
        agent = agent_class(config.agent)(spec, config.params, np.random.default_rng(agent_seq))
    gamma = spec.discount
    period = env.control_timestep()
    steps_held = int(round(spec.success.hold_time / period)) if spec.success else 0
    max_steps = int(round(spec.time_limit / period))
    n, m = spec.state_dim, spec.action_dim
    states = np.empty((max_steps, n))
    if observer is not None:
        nq = env.physics.model.nq
        obs_buf, act_buf = np.empty((max_steps, n)), np.empty((max_steps, m))
        greedy_buf, rew_buf = np.empty((max_steps, m)), np.empty(max_steps)
        qpos_buf = np.empty((max_steps, nq))
        observer.start(config, rep, env, agent)

    rows = []
    try:
        for trial in range(config.trials):
            t0 = time.perf_counter()
            ts = env.reset()
            s = ts.observation["state"]
            s0 = env.task.last_state.copy()
            agent.begin_trial(s)
            ret = disc_ret = 0.0
            discount = 1.0
            k = 0
            while True:
                a = agent.act(s)
                ts = env.step(a)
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
    finally:
        if observer is not None:
            observer.close()
    if save_agent is not None:
        agent.save(save_agent)
    return rows


_progress_queue = None


def _init_worker(queue) -> None:
    global _progress_queue
    _progress_queue = queue


def _worker(
    config: RunConfig, rep: int, observer_factory=None, agents_dir: Path | None = None
) -> tuple[int, list[tuple], dict]:
    record = run_config_record(config, rep)
    queue = _progress_queue
    observer = None if observer_factory is None else observer_factory()
    on_trial = None if queue is None else lambda: queue.put(1)
    save = None if agents_dir is None else agent_path(agents_dir, rep)
    rows = run_repetition(config, rep, on_trial=on_trial, observer=observer, save_agent=save)
    return rep, rows, record


def agent_path(agents_dir: Path, rep: int) -> Path:
    """Where ``run_experiment(save_agents=True)`` keeps repetition ``rep``'s final agent."""
    return Path(agents_dir) / f"rep-{rep:03d}.agent"


# Repetitions always run in worker processes with single-threaded BLAS, so that a result does
# not depend on the number of workers (threaded BLAS may round differently).
_WORKER_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def worker_pool(workers: int | None, jobs: int, queue=None):
    """A spawn-context process pool of ``workers`` (default: all cores, at most ``jobs``)
    whose workers start with single-threaded BLAS; ``queue`` reaches them for progress."""
    import multiprocessing as mp
    import os
    from concurrent.futures import ProcessPoolExecutor

    workers = max(1, min(workers or os.cpu_count() or 1, jobs))
    os.environ.update(_WORKER_ENV)
    return ProcessPoolExecutor(
        workers, mp_context=mp.get_context("spawn"), initializer=_init_worker, initargs=(queue,)
    )


def run_experiment(
    config: RunConfig,
    out: Path,
    workers: int | None = None,
    progress: bool = True,
    observer_factory=None,
    observer_rep: int = 0,
    save_agents: bool = False,
) -> dict[str, Any]:
    """Run all repetitions in ``workers`` processes (default: all cores), writing each
    repetition's CSV and JSON as soon as it finishes, then ``aggregate.csv`` and
    ``summary.json``. Returns the summary. ``save_agents`` keeps each repetition's final
    agent in ``out/agents/rep-NNN.agent`` (``Agent.save``).

    ``observer_factory``, a picklable callable without arguments (e.g. a ``functools.partial``
    of a class), builds a ``RunObserver`` inside the worker of repetition ``observer_rep``
    only (e.g. the rerun stream); the other repetitions run without one."""
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, wait

    queue = mp.get_context("spawn").Queue() if progress else None
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=config.trials * config.reps, unit="trial", desc=config.agent)
    agents_dir = None
    if save_agents:
        agents_dir = out / "agents"
        agents_dir.mkdir(parents=True, exist_ok=True)
    with worker_pool(workers, config.reps, queue) as pool:
        pending = {
            pool.submit(
                _worker, config, rep, observer_factory if rep == observer_rep else None, agents_dir
            )
            for rep in range(config.reps)
        }
        while pending:
            done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            if bar is not None:
                while not queue.empty():
                    bar.update(queue.get_nowait())
            for future in done:
                rep, rows, record = future.result()
                write_repetition(out, config, rep, rows, record)
    if bar is not None:
        bar.close()
    return write_summary(out, config)


def write_summary(out: Path, config: RunConfig) -> dict[str, Any]:
    """Aggregate the run's repetitions into ``aggregate.csv`` and ``summary.json``."""
    spec = load_spec(config.task)
    options = resolve_variant(spec, config.variant).env_options
    period = options.get("control_period", spec.control_period)
    reps = read_repetitions(out)
    write_csv(out / "aggregate.csv", AGGREGATE_COLUMNS, aggregate(reps, period))
    summary = {
        "task": config.task,
        "variant": config.variant,
        "agent": config.agent,
        "params": config.params,
        "seed": config.seed,
        "control_period_s": period,
        **learning_summary(reps, period),
        **normalised_summary(reps, config),
    }
    write_json(out / "summary.json", summary)
    return summary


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
        "seed_derivation": "SeedSequence(seed).spawn(reps)[rep].spawn(2) -> (environment, agent)",
        "versions": package_versions(),
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


def write_repetition(
    out: Path, config: RunConfig, rep: int, rows: list[tuple], record: dict
) -> None:
    write_csv(out / f"rep-{rep:03d}.csv", CSV_COLUMNS, rows)
    write_json(out / f"rep-{rep:03d}.json", record)
