"""µs per control step of each block of sarsa / q-learning, inside a real learning run.

    PYTHONPATH=$PWD python scripts/blocks_value_based.py [--trials 20]

The blocks' methods are wrapped with timers (``time.perf_counter``, ≈ 0.2 µs per call of
overhead each) during one repetition after a warm-up one; the whole ``act`` and ``observe``
are timed too, and the rest of them is the agent's own glue. Blocks: φ(s') (``RbfGrid``
through ``Features.__call__``), Q(s', ·) (``LinearActionValues.values``), the ε-greedy
choice (``EpsilonGreedy.choose``), the update (``Sarsa/QLearning.learn``: its dot products
and the fused trace step). The environment's share is the repetition's time outside
``act`` and ``observe``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import time  # noqa: E402
from collections import defaultdict  # noqa: E402

from lrsel.agents import agent_class  # noqa: E402
from lrsel.experiment import RunConfig, new_agent, run_repetition  # noqa: E402
from lrsel.spec import load_spec  # noqa: E402


def timed(obj, name: str, totals: dict, key: str) -> None:
    """Replace ``obj.name`` (an instance attribute) by a wrapper adding its time to
    ``totals[key]``."""
    fn = getattr(obj, name)

    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        totals[key] += time.perf_counter() - t0
        return out

    setattr(obj, name, wrapper)


def blocks(task: str, name: str, trials: int) -> dict[str, float]:
    params = agent_class(name).resolve_params(load_spec(task), {})
    run_repetition(RunConfig(task, name, params, "nominal", 2, 1, seed=1), 0)  # warm-up
    config = RunConfig(task, name, params, "nominal", trials, 1, seed=0)
    agent = new_agent(config, 0)
    totals: dict[str, float] = defaultdict(float)
    timed(agent, "act", totals, "act")
    timed(agent, "observe", totals, "observe")
    timed(agent, "_phi", totals, "phi(s')")
    timed(agent.q, "values", totals, "Q(s',.)")
    timed(agent.policy, "choose", totals, "choose")
    timed(agent, "learn", totals, "update")
    t0 = time.process_time()
    rows = run_repetition(config, 0, agent=agent)
    total = time.process_time() - t0
    steps = sum(r[3] for r in rows)
    out = {k: v / steps * 1e6 for k, v in totals.items()}
    out["glue"] = (
        out["act"]
        + out["observe"]
        - sum(out[k] for k in ("phi(s')", "Q(s',.)", "choose", "update"))
    )
    out["agent"] = out.pop("act") + out.pop("observe")
    out["env+runner"] = total / steps * 1e6 - out["agent"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=20)
    a = ap.parse_args()
    for task in ("pendulum-swingup", "arm-regulator"):
        for name in ("sarsa", "q-learning"):
            b = blocks(task, name, a.trials)
            parts = "  ".join(f"{k} {v:5.1f}" for k, v in b.items())
            print(f"{task:<17} {name:<10} µs/step: {parts}")


if __name__ == "__main__":
    main()
