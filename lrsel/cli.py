"""Command line: ``lrsel list`` and ``lrsel run``."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from lrsel.errors import UserError


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors in one line, exit code 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _parse_sets(pairs: list[str]) -> dict[str, str]:
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise UserError(f"--set expects key=value, got {pair!r}")
        out[key.strip()] = value.strip()
    return out


def _check_agent(cls, spec, params) -> None:
    """Build the agent once so that bad parameter values fail before anything is written."""
    import numpy as np

    cls(spec, params, np.random.default_rng(0))


def cmd_list(args: argparse.Namespace) -> int:
    from lrsel.agents import AGENTS, FAMILIES
    from lrsel.spec import load_spec, task_names
    from lrsel.variants import EFFECTS

    print("tasks:")
    for name in task_names():
        spec = load_spec(name)
        print(f"  {name:<20} {spec.description} [{spec.source}]")
        for vname, v in spec.variants.items():
            print(f"    --variant {vname:<14} {v.description}")
    print("agents:")
    for family in FAMILIES:
        members = [(n, c) for n, c in AGENTS.items() if c.tags[0] == family]
        if members:
            print(f"  {family}:")
        for name, cls in members:
            print(f"    {name:<18} {cls.description()} [{', '.join(cls.tags[1:])}]")
            for key, p in cls.params.items():
                unit = f" [{p.unit}]" if p.unit else ""
                print(f"      --set {key}=...  {p.doc}{unit}; {p.accepted()}")
    print("effects (variant building blocks):")
    for name, e in EFFECTS.items():
        print(f"  {name:<20} {e.description} ({', '.join(e.domains)})")
    return 0


def _rerun_options(args: argparse.Namespace, reps: int):
    """The parsed ``--rerun`` sink, ``--rerun-every`` (None: auto) and ``--rerun-rep``."""
    if args.rerun is None:
        if args.rerun_rep is not None or args.rerun_every is not None:
            raise UserError("--rerun-rep and --rerun-every need --rerun")
        return None, None, 0
    from lrsel.inspect.sinks import parse_sink

    rep = 0 if args.rerun_rep is None else args.rerun_rep
    if not 0 <= rep < reps:
        raise UserError(f"--rerun-rep must be in 0..{reps - 1} (--reps {reps}), got {rep}")
    every = args.rerun_every or "auto"
    if every != "auto" and not (every.isdigit() and int(every) >= 1):
        raise UserError(f"--rerun-every expects a number of trials >= 1 or auto, got {every!r}")
    return parse_sink(args.rerun), None if every == "auto" else int(every), rep


def _rerun_factory(sink, every: int | None):
    """Check the sink before the run (may start a viewer, or warn and return None)."""
    from functools import partial

    from lrsel.inspect.sinks import make_recorder, prepare_sink

    sink = prepare_sink(sink)
    return None if sink is None else partial(make_recorder, sink, every)


def cmd_run(args: argparse.Namespace) -> int:
    from lrsel.agents import agent_class
    from lrsel.experiment import RunConfig, run_experiment
    from lrsel.spec import load_spec
    from lrsel.variants import resolve_variant

    spec = load_spec(args.task)
    cls = agent_class(args.agent)
    resolve_variant(spec, args.variant)
    if args.trials < 1 or args.reps < 1:
        raise UserError("--trials and --reps must be at least 1")
    params = cls.resolve_params(spec, _parse_sets(args.set))
    _check_agent(cls, spec, params)
    config = RunConfig(
        args.task, args.agent, params, args.variant, args.trials, args.reps, args.seed
    )

    sink, rerun_every, rerun_rep = _rerun_options(args, config.reps)
    out = (
        Path(args.out)
        if args.out
        else Path("runs") / f"{args.task}_{args.agent}_{time.strftime('%Y%m%d-%H%M%S')}"
    )
    if out.exists() and any(out.glob("rep-*.csv")):
        raise UserError(f"output folder {out} already holds results; choose another --out")
    factory = None if sink is None else _rerun_factory(sink, rerun_every)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create output folder {out}: {exc.strerror}") from None

    if args.workers is not None and args.workers < 1:
        raise UserError("--workers must be at least 1")
    summary = run_experiment(
        config, out, args.workers, not args.quiet, observer_factory=factory, observer_rep=rerun_rep
    )
    lo, hi = summary["final_return_ci95"]
    print(
        f"final return {summary['final_return']:.1f} (95% CI {lo:.1f} .. {hi:.1f}), "
        f"90% of learning after {summary['trials_to_90pct']} trials "
        f"({summary['interaction_s_to_90pct']:.0f} s), "
        f"success {100 * summary['final_success_rate']:.0f}%",
        file=sys.stderr,
    )
    print(out)
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from lrsel.plotting import plot_runs

    for d in args.runs:
        if not Path(d).is_dir() or not any(Path(d).glob("rep-*.csv")):
            raise UserError(f"{d} is not a run folder (no rep-*.csv files)")
    if args.labels and len(args.labels) != len(args.runs):
        raise UserError(f"--labels needs {len(args.runs)} names, got {len(args.labels)}")
    print(plot_runs(args.runs, Path(args.out), args.labels, args.title, args.normalised))
    return 0


def cmd_mismatch(args: argparse.Namespace) -> int:
    from lrsel.agents import agent_class
    from lrsel.mismatch import EvalVariant, MismatchPlan, parse_scan, run_mismatch
    from lrsel.spec import load_spec
    from lrsel.variants import resolve_variant

    spec = load_spec(args.task)
    agents = [a.strip() for a in args.agent.split(",") if a.strip()]
    for name in agents:
        cls = agent_class(name)
        _check_agent(cls, spec, cls.resolve_params(spec, _parse_sets(args.set)))
    variants = [EvalVariant(v.strip()) for v in args.eval.split(",") if v.strip()]
    for scan in args.scan:
        variants += parse_scan(scan)
    for v in variants:
        resolve_variant(spec, v.name)
    if min(args.reps, args.trials, args.eval_trials) < 1:
        raise UserError("--reps, --trials and --eval-trials must be at least 1")
    if args.reps < 2:
        raise UserError("--reps must be at least 2 for confidence intervals")
    out = (
        Path(args.out)
        if args.out
        else Path("runs") / f"mismatch_{args.task}_{time.strftime('%Y%m%d-%H%M%S')}"
    )
    if (out / "mismatch.csv").exists():
        raise UserError(f"output folder {out} already holds results; choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    plan = MismatchPlan(
        args.task, agents, reps=args.reps, trials=args.trials, variants=variants,
        eval_trials=args.eval_trials, relearn=not args.no_relearn,
        relearn_scans=args.relearn_scans, seed=args.seed, workers=args.workers,
        overrides=_parse_sets(args.set),
    )  # fmt: skip
    run_mismatch(plan, out, quiet=args.quiet)
    print((out / "mismatch.md").read_text(), file=sys.stderr)
    print(out)
    return 0


def _add_run_options(p: argparse.ArgumentParser, default_out: str) -> None:
    """Options shared by the commands that learn: seed, parameters, workers, output."""
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="run seed; repetitions derive theirs from it (default 0)",
    )
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE",
        help="override an agent parameter (repeatable)",
    )  # fmt: skip
    p.add_argument("--workers", type=int, help="worker processes (default: all cores)")
    p.add_argument("--out", help=f"output folder (default {default_out})")
    p.add_argument("--quiet", action="store_true", help="no progress bars")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="lrsel",
        description="MuJoCo tasks and agents of 'Learning Parameter Selection in Continuous RL'.",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("list", help="list tasks, variants, agents and effects")
    p.set_defaults(func=cmd_list)

    p = sub.add_parser("run", help="run an agent on a task, headless, and write per-trial results")
    p.add_argument("task", help="task name (see 'lrsel list')")
    p.add_argument("--agent", required=True, help="agent name (see 'lrsel list')")
    p.add_argument("--trials", type=int, default=10, help="trials per repetition (default 10)")
    p.add_argument("--reps", type=int, default=1, help="independent repetitions (default 1)")
    p.add_argument(
        "--variant", default="nominal", help="model/environment variant (default nominal)"
    )
    _add_run_options(p, "runs/TASK_AGENT_TIMESTAMP")
    p.add_argument(
        "--rerun",
        metavar="FILE.rrd|spawn|connect[=ADDR]",
        help="record one repetition for the rerun viewer: to a file (headless), a new viewer, "
        "or a running one (default ADDR 127.0.0.1:9876)",
    )
    p.add_argument("--rerun-rep", type=int, help="repetition to record (default 0)")
    p.add_argument(
        "--rerun-every",
        metavar="N|auto",
        help="heat maps of the initial agent, after the first and the last trial and, between "
        "them, every N trials (default auto: as often as keeps them within 3%% of the run time)",
    )
    p.set_defaults(func=cmd_run)

    p = sub.add_parser(
        "plot", help="learning curves of one or more runs with 95%% confidence bands"
    )
    p.add_argument("runs", nargs="+", help="run folders written by 'lrsel run'")
    p.add_argument("--out", required=True, help="figure file (.png, .pdf, .svg)")
    p.add_argument("--labels", nargs="+", help="legend entries, one per run")
    p.add_argument("--title", default="", help="figure title")
    p.add_argument(
        "--normalised", action="store_true",
        help="plot (R - R_zero)/(R_opt - R_zero) against the cached reference (lrsel reference)",
    )  # fmt: skip
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser(
        "mismatch",
        help="learn on the nominal model; evaluate on variants (transfer) and relearn on them",
    )
    p.add_argument("task", help="task name (see 'lrsel list')")
    p.add_argument("--agent", required=True, help="agent name, or several separated by commas")
    p.add_argument("--reps", type=int, default=10, help="repetitions (default 10)")
    p.add_argument("--trials", type=int, default=100, help="learning trials (default 100)")
    p.add_argument(
        "--eval", default="setup", help="variants to evaluate on, comma-separated (default setup)"
    )
    p.add_argument(
        "--scan",
        action="append",
        default=[],
        metavar="EFFECT=v1,v2,...",
        help="scan one effect over values (repeatable)",
    )
    p.add_argument(
        "--eval-trials",
        type=int,
        default=4,
        help="greedy evaluation trials per variant (default 4)",
    )
    p.add_argument(
        "--no-relearn", action="store_true", help="skip learning from scratch on each variant"
    )
    p.add_argument(
        "--relearn-scans", action="store_true", help="also relearn on every scanned value"
    )
    _add_run_options(p, "runs/mismatch_TASK_TIMESTAMP")
    p.set_defaults(func=cmd_mismatch)

    from lrsel.reference.cli import add_parser as add_reference_parser

    add_reference_parser(sub)
    return parser


def _quiet_broken_pipe() -> int:
    """A reader that closed the pipe (``lrsel list | head``) ends the output quietly."""
    import os

    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        code = args.func(args)
        sys.stdout.flush()
        return code
    except BrokenPipeError:
        return _quiet_broken_pipe()
    except UserError as exc:
        print(f"lrsel {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("lrsel: interrupted; repetitions already written are complete", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
