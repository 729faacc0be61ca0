"""µs per control step of each block of sarsa / q-learning, inside a real learning run.

    PYTHONPATH=$PWD python scripts/blocks_value_based.py [--trials 20] [--isolated]

The blocks' methods are wrapped with timers (``time.perf_counter``, wall time: a CPU timer
is a system call of several µs here; the wrapper's own cost, measured around a no-op, is
subtracted per call) during one repetition after a warm-up one; the whole ``act`` and ``observe``
are timed too, and the rest of them is the agent's own glue. Blocks: φ(s') (``RbfGrid``
through ``Features.__call__``), Q(s', ·) (``LinearActionValues.values``), the ε-greedy
choice (``EpsilonGreedy.choose``), the update (``Sarsa/QLearning.learn``: its dot products
and the fused trace step). The environment's share is the repetition's time outside
``act`` and ``observe``.

``--isolated``: each block alone by ``timeit`` (CPU time, min of 7 × 3000 calls) on a random
state, and
one ``act`` + ``observe`` on the cached path; less disturbed by a loaded machine than the
in-run timers (which also add their own overhead), but without the run's cache misses.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import inspect  # noqa: E402
import time  # noqa: E402
import timeit  # noqa: E402
from collections import defaultdict  # noqa: E402

import numpy as np  # noqa: E402

from lrsel.agents import agent_class  # noqa: E402
from lrsel.experiment import RunConfig, new_agent, run_repetition  # noqa: E402
from lrsel.spec import load_spec  # noqa: E402


def timed(obj, name: str, totals: dict, key: str) -> None:
    """Replace ``obj.name`` (an instance attribute) by a wrapper adding its CPU time to
    ``totals[key]`` and counting its calls in ``totals[key, "calls"]``."""
    fn = getattr(obj, name)

    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        totals[key] += time.perf_counter() - t0
        totals[key, "calls"] += 1
        return out

    setattr(obj, name, wrapper)


def wrapper_cost() -> float:
    """Seconds one ``timed`` wrapper adds around a call: inside (what it reports of a no-op)
    and outside (the caller's extra time), together."""

    class Noop:
        def f(self) -> None:
            pass

    calls, totals = 20000, defaultdict(float)
    plain = Noop()
    t0 = time.perf_counter()
    for _ in range(calls):
        plain.f()
    bare = time.perf_counter() - t0
    wrapped = Noop()
    timed(wrapped, "f", totals, "f")
    t0 = time.perf_counter()
    for _ in range(calls):
        wrapped.f()
    return (time.perf_counter() - t0 - bare) / calls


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
    t0 = time.perf_counter()
    rows = run_repetition(config, 0, agent=agent)
    total = time.perf_counter() - t0
    steps = sum(r[3] for r in rows)
    cost = wrapper_cost()
    inner = ("phi(s')", "Q(s',.)", "choose", "update")
    outer_calls = totals["act", "calls"] + totals["observe", "calls"]
    # a block's reported time holds about half a wrapper's cost; act and observe hold the
    # whole cost of the wrappers of the blocks they call, and half of their own
    out = {}
    for k in inner:
        out[k] = max(totals[k] - 0.5 * cost * totals[k, "calls"], 0.0) / steps * 1e6
    inner_calls = sum(totals[k, "calls"] for k in inner)
    agent_s = totals["act"] + totals["observe"] - cost * inner_calls - 0.5 * cost * outer_calls
    out["glue"] = agent_s / steps * 1e6 - sum(out.values())
    out["agent"] = agent_s / steps * 1e6
    out["env+runner"] = (total - agent_s - cost * (inner_calls + outer_calls)) / steps * 1e6
    out["wrapper"] = cost * 1e6
    return out


def us(fn, number: int = 3000, repeat: int = 7) -> float:
    fn()
    timer = timeit.Timer(fn, timer=time.process_time)
    return min(timer.repeat(number=number, repeat=repeat)) / number * 1e6


def isolated(task: str, name: str) -> dict[str, float]:
    spec = load_spec(task)
    agent = agent_class(name)(spec, agent_class(name).resolve_params(spec, {}),
                              np.random.default_rng(0))  # fmt: skip
    rng = np.random.default_rng(1)
    low, high = agent.features.grid.low, agent.features.grid.high
    s, s2 = rng.uniform(low, high), rng.uniform(low, high)
    agent.begin_trial(s)
    agent.q.theta[:] = 1e-3 * rng.normal(size=agent.q.theta.shape)
    q, pol = agent.q, agent.policy
    phi, phi2 = agent.features(s), agent.features(s2)
    q2 = q.values(phi2)
    learn_args = (phi, 1, -1.0, phi2, 0, False)
    if "q_next" in inspect.signature(agent.learn).parameters:  # not before issue 18's change
        learn_args += (q2,)

    def step():
        a = agent.act(s)
        agent.observe(s, a, -1.0, s2, False)
        agent._next = (s, phi, 0)  # the next act takes the cached path again

    out = {
        "phi(s')": us(lambda: agent.features(s2)),
        "Q(s',.)": us(lambda: q.values(phi2)),
        "choose": us(lambda: pol.choose(q2, rng)),
        "update": us(lambda: agent.learn(*learn_args)),
    }
    total = us(step, number=1000)
    out["glue"] = total - sum(out.values())
    out["agent"] = total
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--isolated", action="store_true", help="each block alone by timeit")
    a = ap.parse_args()
    for task in ("pendulum-swingup", "arm-regulator"):
        for name in ("sarsa", "q-learning"):
            b = isolated(task, name) if a.isolated else blocks(task, name, a.trials)
            parts = "  ".join(f"{k} {v:5.1f}" for k, v in b.items())
            print(f"{task:<17} {name:<10} µs/step: {parts}")


if __name__ == "__main__":
    main()
