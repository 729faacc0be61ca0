"""Where an agent's time per control step goes, by block, in real time (no profiler).

    python scripts/block_split.py TASK AGENT [key=value ...] [--trials 20]

Wraps the environment step, the agent's ``act``/``observe``/``end_trial``, the per-step
methods of its parts (critic, LSTD system, actor, policy, Fisher estimate, angle test), and
the shared blocks (LLR search, fit and store, process model, RBF features) with
``time.perf_counter``, runs one repetition (seed 0) after a warm-up one, and prints µs per
control step and calls per step of each, largest first. Times are inclusive (a block's
time contains the blocks it calls), and each wrapper adds about 0.2 µs per call: unlike
cProfile, small functions are not inflated.

``--cprofile``: a cProfile of the same repetition instead (every function, ``--lines`` of
them by ``--sort``), for finding what to wrap.

``--replay``: how much the environment between the agent's calls slows the agent (caches,
branch predictors). Records the agent's calls in a repetition with their CPU time, then
makes the same calls on a new agent with the same seed and no environment between them.
The replayed agent sees the same inputs, so it must return the same actions, and the script
checks that it does. Prints CPU µs per step for each, best of ``--rounds``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import cProfile  # noqa: E402
import pstats  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections import defaultdict  # noqa: E402

import numpy as np  # noqa: E402
from dm_control.rl import control  # noqa: E402

from lrsel import llr, process_model  # noqa: E402
from lrsel.agents.registry import agent_class  # noqa: E402
from lrsel.errors import UserError  # noqa: E402
from lrsel.experiment import RunConfig, new_agent, repetition  # noqa: E402
from lrsel.features import rbf  # noqa: E402
from lrsel.spec import load_spec  # noqa: E402

SHARED = [
    (control.Environment, "step"),
    (llr.LocalLinearModel, "_fit"),
    (llr.LocalLinearModel, "_add"),
    (llr.SampleMemory, "nearest"),
    (llr.SampleMemory, "move_outputs"),
    (llr.SampleMemory, "_store"),
    (process_model.ProcessModel, "local"),
    (process_model.ProcessModel, "add"),
    (rbf.RbfGrid, "_fused"),
]
# (part of the agent, methods): the parts an agent has, by attribute path
OWN = [
    ("", ("act", "observe", "end_trial", "forget")),
    ("critic", ("observe", "gradient", "end_trial", "_update", "_transition_features")),
    ("critic.system", ("record", "_woodbury", "flush", "_refactor")),
    ("actor", ("query", "add", "update")),
    ("policy", ("score_from",)),
    ("fisher", ("add", "vanilla", "forget")),
    ("angle", ("passed",)),
]


def part(agent, path: str):
    """The object at the dotted attribute ``path`` of ``agent`` (None if it has none)."""
    obj = agent
    for name in filter(None, path.split(".")):
        obj = getattr(obj, name, None)
    return obj


def timed(fn, label: str, seconds: dict, calls: dict):
    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        seconds[label] += time.perf_counter() - t0
        calls[label] += 1
        return out

    return wrapper


def recorded(config: RunConfig) -> tuple[list, float, float, int]:
    """(the agent's calls, CPU s of the whole repetition, CPU s inside the agent, steps) of
    repetition 1; each call as (method name, its arguments, the action ``act`` returned),
    copied."""
    agent = new_agent(config, 1)
    calls: list = []
    spent = [0.0]

    def recording(name: str, clock: bool):
        method = getattr(agent, name)

        def call(*args):
            t0 = time.process_time()
            out = method(*args)
            spent[0] += (time.process_time() - t0) if clock else 0.0
            kept = tuple(a.copy() if hasattr(a, "copy") else a for a in args)
            calls.append((name, kept, out.copy() if name == "act" else None))
            return out

        setattr(agent, name, call)

    for name in ("act", "observe", "end_trial"):
        recording(name, clock=True)
    recording("begin_trial", clock=False)
    t0 = time.process_time()
    repetition(config, 1, agent=agent)
    total = time.process_time() - t0
    return calls, total, spent[0], sum(call[0] == "act" for call in calls)


def replayed(config: RunConfig, calls: list) -> tuple[float, int]:
    """(CPU s of ``calls`` made on a new agent with the same seed, how many of its actions
    differ from the recorded ones). Each state is passed as the object the agent last
    received as s' when it equals it, as the loop passes it (the agents recognise the state
    they observed last by identity or by value)."""
    agent = new_agent(config, 1)
    methods = {
        name: getattr(agent, name) for name in ("act", "observe", "end_trial", "begin_trial")
    }
    last, actions = None, []
    t0 = time.process_time()
    for name, args, _ in calls:
        if name == "act":
            (s,) = args
            actions.append(methods["act"](last if last is not None and (last == s).all() else s))
        elif name == "observe":
            s, a, r, s_next, terminal = args
            s = last if last is not None and (last == s).all() else s
            methods["observe"](s, a, r, s_next, terminal)
            last = s_next
        elif name == "begin_trial":
            methods["begin_trial"](*args)
            last = args[0]
        else:
            methods["end_trial"]()
    seconds = time.process_time() - t0
    recorded_actions = [out for name, _, out in calls if name == "act"]
    differ = sum(not np.array_equal(a, b) for a, b in zip(actions, recorded_actions, strict=True))
    return seconds, differ


def replay(config: RunConfig, rounds: int) -> None:
    best = (np.inf, np.inf, np.inf)
    for _ in range(rounds):
        calls, total, inside, steps = recorded(config)
        alone, differ = replayed(config, calls)
        if differ:  # then the replay is another computation, and its time means nothing
            raise SystemExit(f"block_split: the replayed agent chose {differ} other actions")
        best = tuple(
            min(b, v / steps * 1e6) for b, v in zip(best, (total, inside, alone), strict=True)
        )
    total, inside, alone = best
    print(
        f"{config.agent} on {config.task}, {config.trials} trials (CPU µs per control step, best"
        f" of {rounds}; the replay's actions equal the loop's):\n  whole loop {total:.1f}, of"
        f" which the agent {inside:.1f} (with 0.2-0.5 µs of its clock)\n  the agent replayed"
        f" alone {alone:.1f}: the environment between its calls costs it {inside - alone:.1f}"
        f" ({(inside - alone) / alone:.0%})"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("task")
    parser.add_argument("agent")
    parser.add_argument("overrides", nargs="*", help="agent parameters as key=value")
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--cprofile", action="store_true", help="a cProfile instead")
    parser.add_argument("--lines", type=int, default=30, help="--cprofile: functions shown")
    parser.add_argument("--sort", default="tottime", choices=("tottime", "cumulative"))
    parser.add_argument(
        "--replay", action="store_true", help="the agent in the loop against replayed alone"
    )
    parser.add_argument("--rounds", type=int, default=3, help="--replay: rounds, best kept")
    args = parser.parse_args()
    if args.trials < 1 or args.rounds < 1:
        parser.exit(
            2,
            f"block_split: --trials and --rounds must be >= 1, got {args.trials}, {args.rounds}\n",
        )
    bad = [o for o in args.overrides if "=" not in o]
    if bad:
        parser.exit(2, f"block_split: parameters must be key=value, got {' '.join(bad)}\n")
    overrides = dict(o.split("=", 1) for o in args.overrides)
    try:
        params = agent_class(args.agent).resolve_params(load_spec(args.task), overrides)
    except UserError as exc:  # unknown task or agent: one line, exit 2
        parser.exit(2, f"block_split: {exc}\n")
    config = RunConfig(args.task, args.agent, params, trials=args.trials, seed=0)
    repetition(config, 0)  # warm-up: compiled kernels, caches
    if args.replay:
        replay(config, args.rounds)
        return
    if args.cprofile:
        prof = cProfile.Profile()
        prof.runcall(repetition, config, 1)
        pstats.Stats(prof).sort_stats(args.sort).print_stats(args.lines)
        return
    seconds: dict = defaultdict(float)
    calls: dict = defaultdict(int)
    originals = [(cls, name, getattr(cls, name)) for cls, name in SHARED]
    for cls, name, fn in originals:
        setattr(cls, name, timed(fn, f"{cls.__name__}.{name}", seconds, calls))
    agent = new_agent(config, 1)
    for path, names in OWN:
        obj = part(agent, path)
        for name in names if obj is not None else ():
            if callable(getattr(obj, name, None)):
                label = f"{type(obj).__name__}.{name}"
                setattr(obj, name, timed(getattr(obj, name), label, seconds, calls))
    try:
        t0 = time.perf_counter()
        repetition(config, 1, agent=agent)
        total = time.perf_counter() - t0
    finally:
        for cls, name, fn in originals:
            setattr(cls, name, fn)
    steps = calls["Environment.step"]
    per_step = total / steps * 1e6
    print(f"{args.agent} on {args.task}: {total:.2f} s, {steps} steps, {per_step:.0f} µs/step")
    for label in sorted(seconds, key=seconds.get, reverse=True):
        us, n = seconds[label] / steps * 1e6, calls[label] / steps
        print(f"  {label:<36} {us:8.1f} µs/step {n:6.2f} calls/step")


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        print("block_split: interrupted, nothing printed for the unfinished run", file=sys.stderr)
        raise SystemExit(130) from None
