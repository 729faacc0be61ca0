"""Steps per CPU second of sarsa and q-learning beside the zero agent, interleaved in one
process (issue 18; the measure of ``scripts/bench_agents.py``'s ``steps_per_second``).

    nice -n 5 env PYTHONPATH=$PWD python scripts/bench_value_based.py [--trials 20] [--repeats 2]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_agents import steps_per_second  # noqa: E402

TASKS = ("pendulum-swingup", "arm-regulator")
AGENTS = ("zero", "sarsa", "q-learning")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=2)
    a = ap.parse_args()
    for task in TASKS:  # warm-up (numba cache, imports)
        steps_per_second(task, "sarsa", 2)
    best: dict[tuple[str, str], float] = {}
    for _ in range(a.repeats):
        for task in TASKS:
            for agent in AGENTS:
                r = steps_per_second(task, agent, a.trials).cpu
                best[task, agent] = max(best.get((task, agent), 0.0), r)
    print(f"{a.trials} trials, best of {a.repeats}, load {os.getloadavg()[0]:.2f}")
    print(f"{'task':<18} {'agent':<11} {'steps/CPU s':>11} {'ratio':>6} {'agent µs/step':>13}")
    for task in TASKS:
        env = best[task, "zero"]
        for agent in AGENTS:
            r = best[task, agent]
            print(f"{task:<18} {agent:<11} {r:>11.0f} {r / env:>6.2f} {1e6 / r - 1e6 / env:>13.1f}")


if __name__ == "__main__":
    main()
