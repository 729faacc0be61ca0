"""Steps per CPU second of sarsa and q-learning beside the zero agent, in one process.

The cases are interleaved (issue 18; the measure of ``scripts/bench_agents.py``'s
``steps_per_second``).

    nice -n 5 env PYTHONPATH=$PWD python scripts/bench_value_based.py [--trials 20] [--repeats 2]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from lrsel.agents import agent_class  # noqa: E402
from lrsel.spec import load_spec  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_agents import steps_per_second  # noqa: E402

TASKS = ("pendulum-swingup", "arm-regulator")
AGENTS = ("zero", "sarsa", "q-learning")


def transitions(task: str, trials: int) -> list[list[tuple]]:
    """Recorded (s, r, s', terminal) of ``trials`` trials of uniformly random actions."""
    import lrsel

    env = lrsel.load(task, seed=0)
    spec = load_spec(task)
    rng = np.random.default_rng(0)
    out = []
    for _ in range(trials):
        ts = env.reset()
        trial = []
        while not ts.last():
            s = ts.observation["state"]
            ts = env.step(rng.uniform(spec.action_low, spec.action_high))
            trial.append((s, ts.reward, ts.observation["state"], ts.discount == 0.0))
        out.append(trial)
    return out


def agent_only(task: str, agent: str, data: list[list[tuple]], repeats: int) -> float:
    """CPU µs per step of the agent alone (act + observe) replaying recorded transitions
    (its actions are not applied: the cost, not the learning, is measured); the fastest
    trial of all repeats (the least disturbed by other processes)."""
    spec = load_spec(task)
    params = agent_class(agent).resolve_params(spec, {})
    best = np.inf
    for _ in range(repeats):
        ag = agent_class(agent)(spec, params, np.random.default_rng(0))
        for trial in data:
            c0 = time.perf_counter()
            ag.begin_trial(trial[0][0])
            for s, r, s2, term in trial:
                a = ag.act(s)
                ag.observe(s, a, r, s2, term)
            ag.end_trial()
            best = min(best, (time.perf_counter() - c0) / len(trial) * 1e6)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument(
        "--agent-only",
        action="store_true",
        help="only the agents' own µs per step on replayed transitions",
    )
    a = ap.parse_args()
    if a.agent_only:
        for task in TASKS:
            data = transitions(task, 5)
            for agent in AGENTS[1:]:
                agent_only(task, agent, data[:1], 1)  # warm-up
                us = agent_only(task, agent, data, 3 * a.repeats)
                print(f"{task:<18} {agent:<11} agent alone {us:7.1f} µs/step")
        return
    for task in TASKS:  # warm-up (numba cache, imports)
        steps_per_second(task, "sarsa", 2)
    rates: dict[tuple[str, str], list[float]] = {}
    for _ in range(a.repeats):
        for task in TASKS:
            for agent in AGENTS:
                rates.setdefault((task, agent), []).append(
                    steps_per_second(task, agent, a.trials).cpu
                )
    print(f"{a.trials} trials, best of {a.repeats}, load {os.getloadavg()[0]:.2f}")
    print(
        f"{'task':<18} {'agent':<11} {'steps/CPU s':>11} {'ratio':>6} {'agent µs/step':>13}"
        f" {'median round ratio':>18}"
    )
    for task in TASKS:
        env = max(rates[task, "zero"])
        for agent in AGENTS:
            r = max(rates[task, agent])
            per_round = np.median(np.divide(rates[task, agent], rates[task, "zero"]))
            print(
                f"{task:<18} {agent:<11} {r:>11.0f} {r / env:>6.2f} {1e6 / r - 1e6 / env:>13.1f}"
                f" {per_round:>18.2f}"
            )


if __name__ == "__main__":
    main()
