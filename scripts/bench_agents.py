"""Control steps per second of every registered agent on both tasks, beside the env alone.

Each agent learns on each task beside the environment alone (the zero agent) and bare
``mujoco.mj_step``, all measured in the same run.

Sections (all single-threaded BLAS, as in the runner's workers):

* agents: for every agent of ``lrsel.agents.AGENTS`` (plus VGBP-LSTD with
  ``action_form=next_state``) on both tasks, steps/s of ``run_repetition`` — by the trials'
  ``wall_s`` (start-up excluded, the issue's measure) and by this process's CPU time over
  the trials after the first (what one core does, insensitive to other processes queueing
  for the cores of a shared machine) —, the ratio to the zero agent on the same task (goal
  >= 0.5), and bare ``mj_step`` per CPU second (the task's substeps per control step).
  Rounds are interleaved and the best of ``--repeats`` is kept. On a loaded machine the
  best rates of two cases may come from different load phases, so each case is also paired
  with a zero-agent run made just before it, and the median of these paired ratios over the
  rounds is printed ("paired"): the figure to read there.
* full run: one 200-trial VGBP-LSTD pendulum repetition, learning time (goal <= 3 s).
* 2401 RBFs: an LSTD critic on the 7⁴ arm grid of section 7-2-2 fed real arm transitions,
  per-step ``observe`` rate in the batched mode (solve every 4 trials of 200 steps, as VGBP on
  the arm) and the recursive per-step mode; and VGBP-LSTD learning the arm with that grid
  (goals >= 1000 and >= 500 steps/s).
* threads: one VGBP-LSTD pendulum repetition from the Python API with the default BLAS
  threads, with and without lrsel's single-threaded BLAS guard (``run_repetition`` vs its
  ``__wrapped__`` original), in fresh processes, by wall time.

    python scripts/bench_agents.py [--trials 40] [--repeats 3] [--sections agents,full,...]
                                   [--agents sac,sac:critic=lstd,vac-lstd]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from typing import NamedTuple  # noqa: E402

import numpy as np  # noqa: E402

from lrsel.agents import AGENTS, agent_class  # noqa: E402
from lrsel.critics import LstdCritic  # noqa: E402
from lrsel.errors import UserError  # noqa: E402
from lrsel.experiment import RunConfig, run_repetition  # noqa: E402
from lrsel.features import RbfGrid  # noqa: E402
from lrsel.spec import load_spec  # noqa: E402

try:  # absent before the kernels landed: the script also measures the "before" code
    from lrsel.kernels import ENABLED as KERNELS
except ImportError:
    KERNELS = None

TASKS = ("pendulum-swingup", "arm-regulator")
SECTIONS = ("agents", "full", "lstd2401", "threads")


class Rate(NamedTuple):
    """Steps/s by the trials' wall time (the issue's measure) and by this process's CPU time
    (trials after the first; insensitive to other processes waiting for the cores)."""

    wall: float
    cpu: float
    wall_s: float


ARM7 = {"rbf_count": "7,7,7,7"}  # the 2401-RBF grid of section 7-2-2 over the arm's bounds


def steps_per_second(task: str, agent: str, trials: int, **overrides: str) -> Rate:
    """Control steps per second of learning in one repetition (start-up excluded)."""
    spec = load_spec(task)
    params = agent_class(agent).resolve_params(spec, overrides)
    cpu_at_trial_end: list[float] = []
    rows = run_repetition(
        RunConfig(task, agent, params, trials=trials),
        0,
        on_trial=lambda: cpu_at_trial_end.append(time.process_time()),
    )
    wall = sum(r[6] for r in rows)
    cpu = cpu_at_trial_end[-1] - cpu_at_trial_end[0]  # trials 1 .. T-1 (needs T >= 2)
    return Rate(sum(r[3] for r in rows) / wall, sum(r[3] for r in rows[1:]) / cpu, wall)


def mj_step_rate(task: str, steps: int = 2000) -> float:
    """Control steps per CPU second of bare ``mujoco.mj_step`` (the task's substeps each)."""
    import mujoco

    import lrsel

    env = lrsel.load(task)
    env.reset()
    m, d = env.physics.model.ptr, env.physics.data.ptr
    substeps = int(round(env.control_timestep() / m.opt.timestep))
    c0 = time.process_time()
    for _ in range(steps):
        mujoco.mj_step(m, d, nstep=substeps)
    return steps / (time.process_time() - c0)


def agent_cases(only: list[str] | None = None) -> list[tuple[str, str, dict[str, str]]]:
    """Every registered agent (plus VGBP-LSTD with ``action_form=next_state``) on both tasks;
    with ``only``, the zero agent and the entries of ``only``, each ``name`` or
    ``name:key=value[:key=value]`` (an agent with parameter overrides)."""
    if only is None:
        chosen = []
        for name in AGENTS:
            chosen.append((name, {}))
            if name == "vgbp-lstd":
                chosen.append((name, {"action_form": "next_state"}))
    else:
        chosen = [("zero", {})]
        for entry in only:
            name, *sets = entry.split(":")
            if name not in AGENTS:
                raise UserError(f"unknown agent {name!r}; agents: {', '.join(AGENTS)}")
            if not all("=" in kv for kv in sets):
                raise UserError(f"{entry!r}: expected name or name:key=value[:key=value]")
            over = dict(kv.split("=", 1) for kv in sets)
            for task in TASKS:  # a bad override fails here, before anything runs
                agent_class(name).resolve_params(load_spec(task), over)
            if (name, over) not in chosen:
                chosen.append((name, over))
    return [(task, name, over) for task in TASKS for name, over in chosen]


def label(agent: str, overrides: dict[str, str]) -> str:
    return agent + "".join(f" {k}={v}" for k, v in overrides.items())


def bench_agents(trials: int, repeats: int, cases: list[tuple[str, str, dict[str, str]]]) -> None:
    print(
        f"\n## agents: {trials} trials per case, best of {repeats} interleaved rounds; 'paired':"
        " median over rounds of the CPU ratio to a zero-agent run made just before the case"
    )
    best: dict[tuple, Rate] = {}
    paired: dict[tuple, list[float]] = {}
    physics: dict[str, float] = {}
    for _ in range(repeats):
        for task, agent, over in cases:
            key = (task, agent, tuple(over.items()))
            if agent != "zero":  # the load changes within a round: pair each case with
                zero = steps_per_second(task, "zero", trials)  # an environment-alone run
                best[(task, "zero", ())] = best_of(best.get((task, "zero", ())), zero)
            r = steps_per_second(task, agent, trials, **over)
            best[key] = best_of(best.get(key), r)
            if agent != "zero":
                paired.setdefault(key, []).append(r.cpu / zero.cpu)
        for task in TASKS:
            physics[task] = max(physics.get(task, 0.0), mj_step_rate(task))
    print(
        f"{'task':<18} {'agent':<30} {'wall steps/s':>12} {'ratio':>6}"
        f" {'CPU steps/s':>12} {'ratio':>6} {'paired':>6} {'mj_step/s':>10} {'ratio':>6}"
    )
    for task, agent, over in cases:
        key = (task, agent, tuple(over.items()))
        r, env = best[key], best[(task, "zero", ())]
        pair = float(np.median(paired[key])) if key in paired else 1.0
        print(
            f"{task:<18} {label(agent, over):<30} {r.wall:>12.0f} {r.wall / env.wall:>6.2f}"
            f" {r.cpu:>12.0f} {r.cpu / env.cpu:>6.2f} {pair:>6.2f} {physics[task]:>10.0f}"
            f" {r.cpu / physics[task]:>6.2f}"
        )


def best_of(old: Rate | None, new: Rate) -> Rate:
    """The higher rates of two measurements of one case."""
    if old is None:
        return new
    return Rate(max(old.wall, new.wall), max(old.cpu, new.cpu), new.wall_s)


def bench_full_run(trials: int, repeats: int) -> None:
    runs = [steps_per_second("pendulum-swingup", "vgbp-lstd", trials) for _ in range(repeats)]
    steps = 100 * trials
    print(
        f"\n## full run: one {trials}-trial vgbp-lstd pendulum repetition: learning"
        f" {min(r.wall_s for r in runs):.2f} s wall (best of {repeats}: "
        f"{', '.join(f'{r.wall_s:.2f}' for r in runs)}), {steps / max(r.cpu for r in runs):.2f} s"
        " of CPU time (goal <= 3 s)"
    )


def arm_transitions(steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Real arm transitions (s, r, s') under uniformly random actions, trials of 200 steps."""
    import lrsel

    env = lrsel.load("arm-regulator", seed=0)
    rng = np.random.default_rng(0)
    spec = load_spec("arm-regulator")
    S, R, S2 = [], [], []
    ts = env.reset()
    while len(S) < steps:
        s = ts.observation["state"]
        ts = env.step(rng.uniform(spec.action_low, spec.action_high))
        S.append(s)
        R.append(ts.reward)
        S2.append(ts.observation["state"])
        if ts.last():
            ts = env.reset()
    return np.array(S), np.array(R), np.array(S2)


def bench_lstd_2401(repeats: int) -> None:
    spec = load_spec("arm-regulator")
    params = agent_class("vgbp-lstd").resolve_params(spec)
    grid = RbfGrid(params["rbf_low"], params["rbf_high"], [7, 7, 7, 7])
    trial, block = 200, 4
    print(
        f"\n## 2401 RBFs: LstdCritic on the 7^4 arm grid, real arm transitions, {trial}-step trials"
    )
    for mode, steps in (("batched", 4 * block * trial), ("per_step", 60)):
        S, R, S2 = arm_transitions(steps)
        wall, cpu = [], []
        for _ in range(repeats):
            critic = LstdCritic(grid, mode=mode, block_trials=block, cond_warn=None)
            end_trial = getattr(critic, "end_trial", None) or critic.end_of_trial  # older API
            t0, c0 = time.perf_counter(), time.process_time()
            for k in range(steps):
                critic.observe(S[k], R[k], S2[k])
                if (k + 1) % trial == 0 or k + 1 == steps:
                    end_trial()
            wall.append(steps / (time.perf_counter() - t0))
            cpu.append(steps / (time.process_time() - c0))
        what = f"solve every {block} trials" if mode == "batched" else "Sherman-Morrison"
        print(
            f"  {mode:<9} ({what}): {max(wall):>7.0f} critic updates/s wall, {max(cpu):.0f} CPU"
            " (goal >= 1000)"
        )
    trials = 12
    runs = [steps_per_second("arm-regulator", "vgbp-lstd", trials, **ARM7) for _ in range(repeats)]
    print(
        f"  vgbp-lstd on the arm with rbf_count=7,7,7,7: {max(r.wall for r in runs):.0f} steps/s"
        f" wall, {max(r.cpu for r in runs):.0f} CPU (goal >= 500)"
    )


_API_RUN = """
import time, sys
from lrsel.agents import agent_class
from lrsel.experiment import RunConfig, run_repetition
from lrsel.spec import load_spec
spec = load_spec("pendulum-swingup")
params = agent_class("vgbp-lstd").resolve_params(spec)
original = getattr(run_repetition, "__wrapped__", run_repetition)
run = run_repetition if sys.argv[1] == "guarded" else original
rows = run(RunConfig("pendulum-swingup", "vgbp-lstd", params, trials=int(sys.argv[2])), 0)
print(sum(r[3] for r in rows) / sum(r[6] for r in rows))
"""


def bench_threads(trials: int, repeats: int) -> None:
    env = {
        k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")
    }
    print(
        f"\n## threads: Python API, default BLAS threads ({os.cpu_count()} cores), {trials} trials"
    )
    for mode in ("unguarded", "guarded"):
        rates = [
            float(
                subprocess.run(
                    [sys.executable, "-c", _API_RUN, mode, str(trials)],
                    env=env,
                    capture_output=True,
                    text=True,
                    check=True,
                ).stdout  # fmt: skip
            )
            for _ in range(repeats)
        ]
        what = "run_repetition.__wrapped__" if mode == "unguarded" else "run_repetition"
        print(f"  {what:<28} {max(rates):>7.0f} steps/s (best of {repeats})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=40, help="trials per agent measurement")
    parser.add_argument("--repeats", type=int, default=3, help="best of this many rounds")
    parser.add_argument(
        "--full-run-trials", type=int, default=200, help="trials of the full-run section"
    )
    parser.add_argument("--sections", default=",".join(SECTIONS), help="comma-separated sections")
    parser.add_argument(
        "--agents",
        default=None,
        help="comma-separated agents for the agents section, each name or name:key=value "
        "(e.g. sac,sac:critic=lstd); the zero agent is always included (default: every agent)",
    )
    args = parser.parse_args()
    sections = args.sections.split(",")
    unknown = sorted(set(sections) - set(SECTIONS))
    if unknown:
        parser.exit(
            2, f"--sections: unknown {', '.join(unknown)}; sections: {', '.join(SECTIONS)}\n"
        )
    if args.trials < 2 or args.repeats < 1:
        parser.exit(
            2, f"--trials must be >= 2 and --repeats >= 1, got {args.trials}, {args.repeats}\n"
        )
    try:
        cases = agent_cases(None if args.agents is None else args.agents.split(","))
    except (UserError, ValueError) as exc:
        parser.exit(2, f"--agents: {exc}\n")
    print(
        f"numba kernels: {'absent' if KERNELS is None else 'on' if KERNELS else 'off'}; "
        f"OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}; "
        f"load average at start {os.getloadavg()[0]:.2f}"
    )
    # warm-up: numba compiles or loads its cache on first use
    steps_per_second("pendulum-swingup", "vgbp-lstd", 2)
    steps_per_second("arm-regulator", "vgbp-lstd", 2)
    if "agents" in sections:
        bench_agents(args.trials, args.repeats, cases)
    if "full" in sections:
        bench_full_run(args.full_run_trials, args.repeats)
    if "lstd2401" in sections:
        bench_lstd_2401(args.repeats)
    if "threads" in sections:
        bench_threads(60, args.repeats)
    print(f"load average at end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
