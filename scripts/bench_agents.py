"""Control steps per second of the full agent + environment loop, beside the environment alone.

For each VGBP variant on both tasks: steps/s of ``run_repetition`` (agent acting and learning
on the real environment) and of the same loop with the zero agent, measured in the same run,
and their ratio. Also the wall time of one 200-trial VGBP-LSTD pendulum run (goal: < 10 s).
Single-threaded BLAS, as in the runner's workers.

    python scripts/bench_agents.py [--trials 40] [--full-run-trials 200]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import time  # noqa: E402

from lrsel.agents import agent_class  # noqa: E402
from lrsel.experiment import RunConfig, run_repetition  # noqa: E402
from lrsel.spec import load_spec  # noqa: E402


def steps_per_second(task: str, agent: str, trials: int, **overrides) -> tuple[float, float]:
    spec = load_spec(task)
    params = agent_class(agent).resolve_params(spec, {k: str(v) for k, v in overrides.items()})
    t0 = time.perf_counter()
    rows = run_repetition(RunConfig(task, agent, params, trials=trials), 0)
    wall = time.perf_counter() - t0
    return sum(r[3] for r in rows) / wall, wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=40, help="trials per measurement")
    parser.add_argument("--full-run-trials", type=int, default=200)
    args = parser.parse_args()
    cases = [
        ("pendulum-swingup", "vgbp-lstd", {}),
        ("pendulum-swingup", "vgbp-lstd", {"action_form": "next_state"}),
        ("pendulum-swingup", "vgbp-td", {}),
        ("pendulum-swingup", "vgbp-llr", {}),
        ("arm-regulator", "vgbp-lstd", {}),
        ("arm-regulator", "vgbp-lstd", {"action_form": "next_state"}),
        ("arm-regulator", "vgbp-td", {}),
        ("arm-regulator", "vgbp-llr", {}),
    ]
    print(f"{args.trials} trials per case (memories fill during the run)")
    print(f"{'task':<18} {'agent':<24} {'agent+env steps/s':>18} {'env alone':>10} {'ratio':>6}")
    env_alone: dict[str, float] = {}
    for task, agent, overrides in cases:
        if task not in env_alone:
            env_alone[task] = steps_per_second(task, "zero", args.trials)[0]
        sps, _ = steps_per_second(task, agent, args.trials, **overrides)
        label = agent + "".join(f" {k}={v}" for k, v in overrides.items())
        base = env_alone[task]
        print(f"{task:<18} {label:<24} {sps:>18.0f} {base:>10.0f} {sps / base:>6.2f}")
    n = args.full_run_trials
    _, wall = steps_per_second("pendulum-swingup", "vgbp-lstd", n)
    print(f"one {n}-trial vgbp-lstd pendulum run: {wall:.1f} s (goal < 10 s)")


if __name__ == "__main__":
    main()
