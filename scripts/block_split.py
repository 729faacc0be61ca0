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
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import cProfile  # noqa: E402
import pstats  # noqa: E402
import time  # noqa: E402
from collections import defaultdict  # noqa: E402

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("task")
    parser.add_argument("agent")
    parser.add_argument("overrides", nargs="*", help="agent parameters as key=value")
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--cprofile", action="store_true", help="a cProfile instead")
    parser.add_argument("--lines", type=int, default=30, help="--cprofile: functions shown")
    parser.add_argument("--sort", default="tottime", choices=("tottime", "cumulative"))
    args = parser.parse_args()
    bad = [o for o in args.overrides if "=" not in o]
    if bad:
        parser.error(f"parameters must be key=value, got {' '.join(bad)}")
    overrides = dict(o.split("=", 1) for o in args.overrides)
    try:
        params = agent_class(args.agent).resolve_params(load_spec(args.task), overrides)
    except UserError as exc:  # unknown task or agent: one line, exit 2
        parser.exit(2, f"block_split: {exc}\n")
    config = RunConfig(args.task, args.agent, params, trials=args.trials, seed=0)
    repetition(config, 0)  # warm-up: compiled kernels, caches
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
    main()
