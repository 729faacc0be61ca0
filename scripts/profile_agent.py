"""cProfile of one learning repetition of any agent (seed 0), after a warm-up repetition
(numba compiles or loads its cache on first use), single-threaded BLAS as in the workers.

    python scripts/profile_agent.py TASK AGENT [key=value ...] [--trials 30] [--lines 30]
        [--sort tottime|cumulative]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import cProfile  # noqa: E402
import pstats  # noqa: E402

from lrsel.agents import agent_class  # noqa: E402
from lrsel.errors import UserError  # noqa: E402
from lrsel.experiment import RunConfig, run_repetition  # noqa: E402
from lrsel.spec import load_spec  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("task")
    parser.add_argument("agent")
    parser.add_argument("overrides", nargs="*", help="agent parameters as key=value")
    parser.add_argument("--trials", type=int, default=30)
    parser.add_argument("--lines", type=int, default=30)
    parser.add_argument("--sort", default="tottime", choices=("tottime", "cumulative"))
    args = parser.parse_args()
    bad = [o for o in args.overrides if "=" not in o]
    if bad:
        parser.error(f"parameters must be key=value, got {' '.join(bad)}")
    overrides = dict(o.split("=", 1) for o in args.overrides)
    try:
        params = agent_class(args.agent).resolve_params(load_spec(args.task), overrides)
    except UserError as exc:  # unknown task, agent or parameter: one line, exit 2
        parser.exit(2, f"profile_agent: {exc}\n")
    run_repetition(RunConfig(args.task, args.agent, params, "nominal", 2, 1, seed=0), 0)
    config = RunConfig(args.task, args.agent, params, "nominal", args.trials, 1, seed=0)
    prof = cProfile.Profile()
    prof.enable()
    run_repetition(config, 0)
    prof.disable()
    pstats.Stats(prof).sort_stats(args.sort).print_stats(args.lines)


if __name__ == "__main__":
    main()
