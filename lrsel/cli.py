"""Command line: ``lrsel list``, ``run``, ``plot``, ``compare``, ``mismatch``, ``sweep``,
``sensitivity``, ``reference`` and ``render``.

Exit codes: 0 done; 1 a repetition failed (the others finished) or results could not be
written; 2 bad input (one line, nothing written); 130/143 stopped by SIGINT/SIGTERM
(finished repetitions kept: the same command continues).
"""

from __future__ import annotations

import argparse
import shlex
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
    cls.build(spec, params, 0)


def _at_least(minimum: int, **options: int | None) -> None:
    """``UserError`` for the first option (``--name``) below ``minimum``."""
    for name, value in options.items():
        if value is not None and value < minimum:
            flag = "--" + name.replace("_", "-")
            raise UserError(f"{flag} must be at least {minimum}, got {value}")


def _check_variants(task: str, names) -> None:
    """Every variant parses, stays within its bounds, compiles and has a control period the
    model can run (``lrsel.load`` builds it; no step is taken)."""
    from lrsel.loading import load

    for name in dict.fromkeys(names):
        load(task, name, seed=0)


def _out_folder(args: argparse.Namespace, default: str) -> Path:
    return (
        Path(args.out) if args.out else Path("runs") / f"{default}_{time.strftime('%Y%m%d-%H%M%S')}"
    )


def _continue_command(args: argparse.Namespace, out: Path) -> str:
    """The command that continues this one: the same arguments, with ``--out`` fixed."""
    argv = list(args.argv)
    if not any(a == "--out" or a.startswith("--out=") for a in argv):
        argv += ["--out", str(out)]
    return shlex.join(["lrsel", *argv])


def _ending_on_a_signal() -> None:
    """The process ends now: a further Ctrl-C or SIGTERM (also while the interpreter shuts
    down, when Python's handlers are gone) must not turn the exit code into a kill."""
    import signal

    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, signal.SIG_IGN)


def _stopped(args: argparse.Namespace, out: Path, stop) -> int:
    _ending_on_a_signal()
    print(
        f"lrsel {args.command}: stopped: {stop.reason}; {stop.kept} of {stop.total} "
        f"repetitions are finished and kept in {out}; continue with: "
        f"{_continue_command(args, out)}",
        file=sys.stderr,
    )
    return stop.code


def _report_failures(args: argparse.Namespace, failures: dict, where: Path) -> int:
    if not failures:
        return 0
    print(
        f"lrsel {args.command}: {len(failures)} repetition(s) failed (reasons above and in "
        f"{where}); the results are over the others",
        file=sys.stderr,
    )
    return 1


def cmd_list(args: argparse.Namespace) -> int:
    from lrsel.agents import AGENTS, FAMILIES
    from lrsel.spec import load_spec, task_names
    from lrsel.variants import EFFECTS

    broken = 0
    print("tasks:")
    for name in _listed_tasks(args.paths) if args.paths else task_names():
        try:
            spec = load_spec(name)
        except UserError as exc:  # one broken file spoils only its own entry
            print(f"lrsel list: error: {exc}", file=sys.stderr)
            broken += 1
            continue
        print(f"  {name:<20} {spec.description} [{spec.source}]")
        for vname, v in spec.variants.items():
            print(f"    --variant {vname:<14} {v.description}")
    if args.paths:
        return 2 if broken else 0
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
    return 2 if broken else 0


def _listed_tasks(paths: list[str]) -> list[str]:
    """Task files named on the command line; a folder stands for its ``*.toml`` files."""
    out = []
    for text in paths:
        path = Path(text)
        if path.is_dir():
            out += sorted(str(p) for p in path.glob("*.toml"))
        elif path.suffix == ".toml" or path.exists():
            out.append(str(path))
        else:
            raise UserError(f"{text}: no such task file or folder")
    return out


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


def _rerun_factory(sink, every: int | None, force: bool = False):
    """Check the sink before the run (may start a viewer, or warn and return None)."""
    from functools import partial

    from lrsel.inspect import make_recorder
    from lrsel.inspect.sinks import prepare_sink

    sink = prepare_sink(sink, force)
    return None if sink is None else partial(make_recorder, sink, every)


def cmd_run(args: argparse.Namespace) -> int:
    from lrsel.agents import agent_class
    from lrsel.experiment import DEFAULT_EVAL_TRIALS, RunConfig, has_greedy_action
    from lrsel.jobs import Job, JobRunner, RunStopped
    from lrsel.runs import Run, check_folder, write_summary
    from lrsel.spec import load_spec

    spec = load_spec(args.task)
    cls = agent_class(args.agent)
    _at_least(1, trials=args.trials, reps=args.reps, workers=args.workers)
    _at_least(1, eval_every=args.eval_every)
    _at_least(0, seed=args.seed, eval_trials=args.eval_trials)
    eval_trials = DEFAULT_EVAL_TRIALS if args.eval_trials is None else args.eval_trials
    if args.eval_every is not None and eval_trials == 0:
        raise UserError("--eval-every needs --eval-trials of at least 1")
    if args.eval_trials is None and not has_greedy_action(args.agent):
        eval_trials = 0  # nothing to evaluate by default (e.g. random)
    elif eval_trials > 0 and not has_greedy_action(args.agent):
        raise UserError(f"agent {args.agent} has no greedy action to evaluate; drop --eval-*")
    _check_variants(args.task, [args.variant])
    params = cls.resolve_params(spec, _parse_sets(args.set))
    _check_agent(cls, spec, params)
    config = RunConfig(
        args.task, args.agent, params, args.variant, args.trials, args.reps, args.seed,
        eval_every=args.eval_every or 0, eval_trials=eval_trials,
    )  # fmt: skip
    sink, rerun_every, rerun_rep = _rerun_options(args, config.reps)
    out = _out_folder(args, f"{spec.name}_{args.agent}")
    run = Run(config, out, "learn-save-agent" if args.save_agents else "learn")
    check_folder(out, run.fingerprint, run.configuration)
    factory = None
    if sink is not None and run.status(rerun_rep) == "finished":
        print(f"lrsel run: repetition {rerun_rep} is finished: nothing to record", file=sys.stderr)
    elif sink is not None:
        factory = _rerun_factory(sink, rerun_every, args.force)

    jobs = [Job(run, r, factory if r == rerun_rep else None) for r in range(config.reps)]
    try:
        outcome = JobRunner(args.workers, not args.quiet, desc=args.agent).run(jobs)
    except RunStopped as stop:
        return _stopped(args, out, stop)
    summary = write_summary(run)
    if "final_return" in summary:
        print(end_of_run_lines(summary), file=sys.stderr)
    print(out)
    return _report_failures(args, outcome.failures, out / "summary.json")


def _number(value, fmt: str, none: str = "n/a") -> str:
    return none if value is None else format(value, fmt)


def _ci(pair) -> str:
    lo, hi = pair
    if lo is None or hi is None:
        return "95% CI n/a with one repetition"
    return f"95% CI {lo:.1f} .. {hi:.1f}"


def end_of_run_lines(summary: dict) -> str:
    """What ``lrsel run`` reports at the end: the greedy policy learned (when evaluated) and
    the exploring learning trials, each labelled."""
    s = summary
    tail = s["final_trials"]
    lines = []
    if s.get("greedy_return") is not None:
        lines.append(
            f"learned (greedy) policy, {s['greedy_trials']} trial"
            f"{'s' if s['greedy_trials'] != 1 else ''} after learning: return "
            f"{s['greedy_return']:.1f} ({_ci(s['greedy_return_ci95'])}), normalised score "
            f"{_number(s.get('greedy_normalised_score'), '.3f')}, success "
            f"{100 * s['greedy_success_rate']:.0f}%"
        )
    lines.append(
        f"exploring learning trials, last {tail}: return {s['final_return']:.1f} "
        f"({_ci(s['final_return_ci95'])}), normalised score "
        f"{_number(s.get('final_normalised_score'), '.3f')}, success "
        f"{100 * s['final_success_rate']:.0f}%; 90% of learning after trial "
        f"{s['trials_to_90pct']} ({s['interaction_s_to_90pct']:.0f} s of interaction)"
    )
    for key in ("greedy_score_reason", "normalised_score_reason"):
        if s.get(key) and "eval_trials = 0" not in s[key]:
            lines.append(f"normalised score n/a: {s[key]}")
            break
    return "\n".join(lines)


def _run_folders(paths: list[str]) -> list[Path]:
    """The run folders named, or found beneath the folders named (a sweep)."""
    from lrsel.results import find_runs

    for d in paths:
        if not Path(d).is_dir():
            raise UserError(f"{d} is not a run folder (no rep-*.csv files)")
    return find_runs(paths)


def cmd_plot(args: argparse.Namespace) -> int:
    from lrsel.plotting import plot_runs
    from lrsel.results import compare_rows

    runs = _run_folders(args.runs)
    if args.labels and len(args.labels) != len(runs):
        raise UserError(f"--labels needs {len(runs)} names (one per run), got {len(args.labels)}")
    # by default the legend names each run as lrsel compare does (agent, variant, parameters
    # that differ), so the points of a sweep are told apart
    labels = args.labels or [row["label"] for row in compare_rows(runs)]
    print(plot_runs(runs, Path(args.out), labels, args.title, args.normalised))
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from lrsel.plotting import plot_compare
    from lrsel.records import atomic_write_text, check_writable, write_csv
    from lrsel.results import COMPARE_COLUMNS, compare_markdown, compare_rows

    table = Path(args.table)
    if table.suffix != ".csv":
        raise UserError(f"--table expects a .csv file name, got {args.table!r}")
    if args.out and Path(args.out).suffix.lower() not in (".png", ".pdf", ".svg"):
        raise UserError(f"--out expects a .png, .pdf or .svg file, got {args.out!r}")
    check_writable(table.parent)
    rows = compare_rows(_run_folders(args.runs), args.labels)
    write_csv(table, COMPARE_COLUMNS, [[r[c] for c in COMPARE_COLUMNS] for r in rows])
    markdown = compare_markdown(rows)
    atomic_write_text(table.with_suffix(".md"), markdown)
    print(markdown, end="")
    print(f"lrsel compare: wrote {table} and {table.with_suffix('.md')}", file=sys.stderr)
    if args.out:
        print(f"lrsel compare: wrote {plot_compare(rows, Path(args.out), args.title)}",
              file=sys.stderr)  # fmt: skip
    return 0


def cmd_mismatch(args: argparse.Namespace) -> int:
    from lrsel.agents import agent_class
    from lrsel.jobs import RunStopped
    from lrsel.mismatch import EvalVariant, MismatchPlan, parse_scan, run_mismatch
    from lrsel.spec import load_spec

    spec = load_spec(args.task)
    _at_least(1, reps=args.reps, trials=args.trials, eval_trials=args.eval_trials)
    _at_least(1, workers=args.workers)
    _at_least(0, seed=args.seed)
    if args.reps < 2:
        raise UserError("--reps must be at least 2 for confidence intervals")
    agents = [a.strip() for a in args.agent.split(",") if a.strip()]
    for name in agents:
        cls = agent_class(name)
        _check_agent(cls, spec, cls.resolve_params(spec, _parse_sets(args.set)))
    variants = [EvalVariant(v.strip()) for v in args.eval.split(",") if v.strip()]
    for scan in args.scan:
        variants += parse_scan(scan)
    _check_variants(args.task, ["nominal", *(v.name for v in variants)])
    out = _out_folder(args, f"mismatch_{spec.name}")
    plan = MismatchPlan(
        args.task, agents, reps=args.reps, trials=args.trials, variants=variants,
        eval_trials=args.eval_trials, relearn=not args.no_relearn,
        relearn_scans=args.relearn_scans, seed=args.seed, workers=args.workers,
        overrides=_parse_sets(args.set),
    )  # fmt: skip
    try:
        _, failures = run_mismatch(plan, out, quiet=args.quiet)
    except RunStopped as stop:
        return _stopped(args, out, stop)
    print((out / "mismatch.md").read_text(), file=sys.stderr)
    print(out)
    return _report_failures(args, failures, out)


def _sweep_from_args(args: argparse.Namespace):
    from lrsel.sweep import Sweep, parse_grid, parse_random

    _at_least(1, trials=args.trials, reps=args.reps, workers=args.workers)
    _at_least(0, seed=args.seed, samples=args.samples)
    _at_least(0, eval_every=args.eval_every, eval_trials=args.eval_trials)
    agents = tuple(a.strip() for a in args.agent.split(",") if a.strip())
    variants = tuple(dict.fromkeys(v.strip() for v in args.variant if v.strip()))
    grid = dict(parse_grid(g) for g in args.grid)
    zipped = dict(parse_grid(z, "--zip") for z in args.zip)
    for option, pairs in (("--grid", args.grid), ("--zip", args.zip)):
        keys = [parse_grid(t, option)[0] for t in pairs]
        dup = next((k for k in keys if keys.count(k) > 1), None)
        if dup:
            raise UserError(f"parameter {dup} is given twice with {option}")
    return Sweep(
        args.task, agents, grid, zipped, tuple(parse_random(r) for r in args.random),
        samples=args.samples or 0,
        design="one-at-a-time" if args.one_at_a_time else "factorial",
        reps=args.reps, trials=args.trials, variants=variants or ("nominal",), seed=args.seed,
        overrides=_parse_sets(args.set), eval_every=args.eval_every or 0,
        eval_trials=args.eval_trials or 0,
    )  # fmt: skip


def cmd_sweep(args: argparse.Namespace) -> int:
    from functools import partial

    from lrsel.jobs import RunStopped
    from lrsel.ray_backend import make_backend, ray_available
    from lrsel.sweep import plan, run_sweep

    sweep = _sweep_from_args(args)
    if args.backend == "ray" and not ray_available():
        make_backend("ray")  # the one-line error
    if args.backend == "local" and args.address:
        raise UserError("--address needs --backend ray")
    if args.backend not in ("local", "ray"):
        raise UserError(f"unknown backend {args.backend!r}; accepted: local, ray")
    _check_variants(sweep.task, sweep.variants)
    out = _out_folder(args, f"sweep_{Path(sweep.task).stem}")
    plan(sweep, out)  # every value checked before a backend starts
    backend = partial(make_backend, args.backend, args.workers, args.address)
    try:
        result = run_sweep(sweep, out, args.workers, backend, progress=not args.quiet)
    except RunStopped as stop:
        return _stopped(args, out, stop)
    n = len(result.points)
    print(
        f"lrsel sweep: {n} point(s) x {sweep.reps} repetition(s): {result.finished} run now, "
        f"{result.skipped} finished before; table in {out / 'sweep.csv'}",
        file=sys.stderr,
    )
    print(out)
    return _report_failures(args, result.failures, out)


def cmd_sensitivity(args: argparse.Namespace) -> int:
    from lrsel.sensitivity import sensitivity_report

    out = Path(args.out) if args.out else Path(args.sweeps[0])
    print(sensitivity_report([Path(d) for d in args.sweeps], out))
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
    p.add_argument(
        "--out",
        help=f"output folder (default {default_out}); the same command with the same --out "
        "continues an interrupted run",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bars")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="lrsel",
        description="MuJoCo tasks and agents of 'Learning Parameter Selection in Continuous RL'.",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("list", help="list tasks, variants, agents and effects")
    p.add_argument(
        "paths", nargs="*", metavar="PATH",
        help="task files (or folders of them) to check and list instead of the built-in tasks",
    )  # fmt: skip
    p.set_defaults(func=cmd_list)

    p = sub.add_parser("run", help="run an agent on a task, headless, and write per-trial results")
    p.add_argument("task", help="task name (see 'lrsel list') or path to a task file (.toml)")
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
    p.add_argument("--force", action="store_true", help="overwrite an existing --rerun FILE.rrd")
    p.add_argument(
        "--rerun-every",
        metavar="N|auto",
        help="heat maps of the initial agent, after the first and the last trial and, between "
        "them, every N trials (default auto: as often as keeps them within 3%% of the run time)",
    )
    p.add_argument(
        "--save-agents", action="store_true",
        help="keep each repetition's final agent in OUT/rep-NNN.agent (for lrsel render)",
    )  # fmt: skip
    p.add_argument(
        "--eval-trials", type=int, metavar="M",
        help="greedy trials (no exploration, no learning) after learning, and at every "
        "--eval-every, written to OUT/eval-NNN.csv (default 4 for agents with a greedy "
        "policy; 0: none)",
    )  # fmt: skip
    p.add_argument(
        "--eval-every", type=int, metavar="N",
        help="also evaluate the greedy policy after every N learning trials (default: only "
        "after the last)",
    )  # fmt: skip
    p.set_defaults(func=cmd_run)

    p = sub.add_parser(
        "plot", help="learning curves of one or more runs with 95%% confidence bands"
    )
    p.add_argument(
        "runs", nargs="+",
        help="run folders written by 'lrsel run', or folders holding run folders (a sweep)",
    )  # fmt: skip
    p.add_argument("--out", required=True, help="figure file (.png, .pdf, .svg)")
    p.add_argument("--labels", nargs="+", help="legend entries, one per run")
    p.add_argument("--title", default="", help="figure title")
    p.add_argument(
        "--normalised", action="store_true",
        help="plot (R - R_zero)/(R_opt - R_zero) against the cached reference (lrsel reference)",
    )  # fmt: skip
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser(
        "compare",
        help="one table (CSV and Markdown) comparing runs: final return with 95%% CI, "
        "normalised score, time to 90%%, success, greedy score; optionally one figure",
    )
    p.add_argument(
        "runs", nargs="+", metavar="RUN_DIR",
        help="run folders, or folders holding run folders (a sweep: every run beneath it)",
    )  # fmt: skip
    p.add_argument(
        "--table", default="compare.csv",
        help="table file (default compare.csv); the Markdown version goes beside it (.md)",
    )  # fmt: skip
    p.add_argument("--out", metavar="FIG.png", help="also draw the comparison (.png, .pdf, .svg)")
    p.add_argument("--labels", nargs="+", help="names of the runs, one per run found")
    p.add_argument("--title", default="", help="figure title")
    p.set_defaults(func=cmd_compare)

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

    p = sub.add_parser(
        "sweep",
        help="learn over a grid (or random sample) of agent parameters x repetitions; "
        "continuable, local or on Ray",
    )
    p.add_argument("task", help="task name (see 'lrsel list') or path to a task file (.toml)")
    p.add_argument("--agent", required=True, help="agent name, or several separated by commas")
    p.add_argument(
        "--grid", action="append", default=[], metavar="KEY=V1,V2,...",
        help="sweep a parameter over values (repeatable; the product is swept); vector "
        "values in brackets: model_scaling=[1,0.1,1],[1,0.2,1]",
    )  # fmt: skip
    p.add_argument(
        "--zip", action="append", default=[], metavar="KEY=V1,V2,...",
        help="parameters varied together (repeatable; equal-length lists, one axis)",
    )  # fmt: skip
    p.add_argument(
        "--random", action="append", default=[], metavar="KEY=LO:HI[:log]",
        help="draw a numeric parameter uniformly (log-uniformly) from LO..HI (with --samples)",
    )  # fmt: skip
    p.add_argument("--samples", type=int, help="random points to draw (with --random)")
    p.add_argument(
        "--one-at-a-time", action="store_true",
        help="vary each --grid/--zip axis alone around the defaults (the thesis' studies) "
        "instead of sweeping the product",
    )  # fmt: skip
    p.add_argument("--reps", type=int, default=5, help="repetitions per point (default 5)")
    p.add_argument("--trials", type=int, default=100, help="trials per repetition (default 100)")
    p.add_argument(
        "--variant", action="append", default=[],
        help="model/environment variant (default nominal); repeat to sweep several",
    )  # fmt: skip
    p.add_argument("--eval-every", type=int, help="greedy evaluation every N learning trials")
    p.add_argument(
        "--eval-trials", type=int,
        help="greedy trials per evaluation, after learning and every --eval-every trials "
        "(default 0: a sweep evaluates only when asked, unlike lrsel run)",
    )  # fmt: skip
    p.add_argument(
        "--backend", default="local", help="local (processes, default) or ray (Ray tasks)"
    )
    p.add_argument("--address", help="Ray cluster address (default: start a local Ray instance)")
    _add_run_options(p, "runs/sweep_TASK_TIMESTAMP")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser(
        "sensitivity",
        help="score against each swept parameter, and each agent's tuning effort, of sweeps",
    )
    p.add_argument(
        "sweeps", nargs="+", metavar="SWEEP_DIR", help="folders written by 'lrsel sweep'"
    )
    p.add_argument(
        "--out", help="folder for sensitivity.md, .json and the figures (default: the first sweep)"
    )
    p.set_defaults(func=cmd_sensitivity)

    from lrsel.reference.cli import add_parser as add_reference_parser

    add_reference_parser(sub)
    from lrsel.render import add_parser as add_render_parser

    add_render_parser(sub)
    return parser


def _quiet_broken_pipe() -> int:
    """A reader that closed the pipe (``lrsel list | head``) ends the output quietly."""
    import os

    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    args.argv = argv
    try:
        code = args.func(args)
        sys.stdout.flush()
        return code
    except BrokenPipeError:
        return _quiet_broken_pipe()
    except UserError as exc:
        print(f"lrsel {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # e.g. a full disk while writing a summary
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"lrsel {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        _ending_on_a_signal()
        print(f"lrsel {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
