"""CPU µs per control step of an actor-critic agent's blocks (issue 18: what limits it).

    python scripts/bench_ac_blocks.py TASK AGENT [key=value ...] [--trials 30]

Runs one repetition (seed 0, after a 2-trial warm-up for numba) with the agent's methods and
its blocks' methods wrapped by thread-CPU timers, and prints each block's inclusive time per
control step, indented under the block that calls it. The timers cost about a microsecond
per call, so the small blocks read high by that much.
"""

from __future__ import annotations

import argparse
import collections
import time

import lrsel.experiment as experiment
from lrsel.agents import agent_class
from lrsel.experiment import RunConfig, new_agent, repetition
from lrsel.spec import load_spec

_clock = time.thread_time_ns


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("task")
    parser.add_argument("agent")
    parser.add_argument("overrides", nargs="*", help="key=value parameter overrides")
    parser.add_argument("--trials", type=int, default=30)
    args = parser.parse_args()
    over = dict(kv.split("=", 1) for kv in args.overrides)
    params = agent_class(args.agent).resolve_params(load_spec(args.task), over)
    repetition(RunConfig(args.task, args.agent, params, trials=2), 0)  # warm-up
    config = RunConfig(args.task, args.agent, params, trials=args.trials, seed=0)

    spent: dict[str, int] = collections.defaultdict(int)
    order: list[str] = []

    def wrap(obj, name: str, label: str) -> None:
        if obj is None or not hasattr(obj, name):
            return
        fn = getattr(obj, name)

        def timed(*a, **k):
            t0 = _clock()
            try:
                return fn(*a, **k)
            finally:
                spent[label] += _clock() - t0

        setattr(obj, name, timed)
        order.append(label)

    agent = new_agent(config, 0)
    critic = getattr(agent, "critic", None)
    system = getattr(critic, "system", None)
    wrap(agent, "act", "agent.act")
    wrap(agent, "observe", "agent.observe")
    wrap(getattr(agent, "policy", None), "score_from", "  ψ (policy.score_from)")
    wrap(getattr(agent, "fisher", None), "add", "  Fisher sum (fisher.add)")
    wrap(critic, "observe", "  critic.observe")
    wrap(critic, "_transition_features", "    φ(s), φ(s') (validation, cache, RBF)")
    wrap(getattr(critic, "features", None), "_phi", "      RBF φ (features._phi, also in act)")
    wrap(critic, "_update", "    TD/LSTD update (critic._update)")
    wrap(system, "record", "    LSTD system.record (solve after the step)")
    wrap(system, "_woodbury", "      Woodbury solve")
    wrap(getattr(agent, "angle", None), "passed", "  angle test")
    wrap(getattr(agent, "fisher", None), "vanilla", "  F w (fisher.vanilla)")
    wrap(agent, "forget", "  critic forgetting after an update")
    wrap(system, "flush", "    rank-one terms into A (dgemm)")
    wrap(system, "_refactor", "    LU of A and θ (refactorisation)")
    wrap(getattr(agent, "fisher", None), "forget", "  Fisher forgetting")
    wrap(agent, "end_trial", "agent.end_trial")

    load = experiment.load

    def timed_load(*a, **k):
        env = load(*a, **k)
        wrap(env, "step", "env.step")
        wrap(env, "reset", "env.reset")
        return env

    experiment.load = timed_load
    t0 = _clock()
    rows = repetition(config, 0, agent=agent).rows
    total = _clock() - t0
    experiment.load = load
    steps = sum(r[3] for r in rows)
    updates = sum(r[9] for r in rows)
    print(
        f"{args.task} {args.agent} {over or ''}: {steps} steps, {updates} actor updates, "
        f"{total / 1e3 / steps:.1f} µs CPU per step in all"
    )
    for label in dict.fromkeys(order):
        if label in spent:
            print(f"  {label:<52} {spent[label] / 1e3 / steps:8.1f} µs/step")


if __name__ == "__main__":
    main()
