"""cProfile of one sarsa/q-learning repetition (30 trials, seed 0) after a warm-up one.

PYTHONPATH=$PWD python scripts/profile_value_based.py TASK AGENT [N_LINES]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import cProfile  # noqa: E402
import pstats  # noqa: E402
import sys  # noqa: E402

from lrsel.agents import agent_class  # noqa: E402
from lrsel.experiment import RunConfig, run_repetition  # noqa: E402
from lrsel.spec import load_spec  # noqa: E402


def main() -> None:
    task, agent = sys.argv[1], sys.argv[2]
    lines = int(sys.argv[3]) if len(sys.argv) > 3 else 30
    params = agent_class(agent).resolve_params(load_spec(task), {})
    run_repetition(RunConfig(task, agent, params, "nominal", 2, 1, seed=0), 0)  # warm-up
    config = RunConfig(task, agent, params, "nominal", 30, 1, seed=0)
    prof = cProfile.Profile()
    prof.enable()
    run_repetition(config, 0)
    prof.disable()
    pstats.Stats(prof).sort_stats("tottime").print_stats(lines)


if __name__ == "__main__":
    main()
