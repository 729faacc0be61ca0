"""Parameter sweeps: agents × variants × points of a parameter design × repetitions.

A ``Sweep`` describes the study; ``plan`` turns it into ``Point`` s (one per agent, variant
and parameter point, each a ``lrsel.runs.Run`` with its own folder) and checks every value
against the agent's declared types and limits (``lrsel.agents.params``) *before* anything
is created; ``run_sweep`` runs every point × repetition as one job of the shared
``lrsel.jobs.JobRunner`` (one progress bar over all trials; an interrupted sweep continues
when run again: finished repetitions are kept and never run twice), then writes each
point's ``summary.json`` and the sweep's ``sweep.csv`` (``SWEEP_COLUMNS``, one row per
point and agent) and ``sweep.json`` (the design and every point's folder).

Designs (``Sweep.design``):

* ``factorial`` (default): the Cartesian product of the axes. An axis is one ``--grid``
  key (its values), all ``--zip`` keys together (equal-length lists varied in lockstep), or
  the ``--random`` keys (``samples`` points drawn uniformly, or log-uniformly with ``:log``,
  from ``lo:hi``; integers rounded, reals to 6 significant digits; drawn from ``seed``, so
  the same command draws the same points).
* ``one-at-a-time``: the thesis' design (Figures 4-5, 7-2, 7-3): every axis varied alone
  while the other parameters keep their base values (the task's defaults and ``--set``);
  the base point is run once.

Folder layout: ``OUT/AGENT/KEY=VALUE_KEY=VALUE`` (``OUT/AGENT@VARIANT/...`` for variants
other than nominal), named by every swept key's value at that point, so that a sweep with
an extended grid reuses the points it shares with an earlier one. All points use the same
seed: repetition r of every point starts from the same random streams (common random
numbers), so differences between points are not differences of luck.
"""

from __future__ import annotations

import csv
import itertools
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lrsel.agents import agent_class
from lrsel.agents.base import Agent
from lrsel.agents.params import Param
from lrsel.errors import UserError
from lrsel.experiment import RunConfig
from lrsel.records import write_csv, write_json
from lrsel.runs import Run

__all__ = [
    "SWEEP_COLUMNS",
    "Axis",
    "Point",
    "RandomRange",
    "Sweep",
    "SweepResult",
    "parse_grid",
    "parse_random",
    "plan",
    "run_sweep",
    "sweep_rows",
]

DESIGNS = ("factorial", "one-at-a-time")
SWEEP_COLUMNS = (
    "agent", "variant", "reps", "failed_reps", "trials",
    "final_return", "final_return_ci95_low", "final_return_ci95_high",
    "final_normalised_score", "final_normalised_ci95_low", "final_normalised_ci95_high",
    "trials_to_90pct", "interaction_s_to_90pct", "final_success_rate",
    "greedy_return", "greedy_normalised_score", "folder",
)  # fmt: skip
"""Columns of ``sweep.csv`` after ``agent, variant`` and one column per swept key (in the
order the keys were given): the summary figures of ``lrsel.analysis.learning_summary`` and
``lrsel.experiment.normalised_summary`` over the point's finished repetitions; the
normalised score's 95 % CI is over the repetitions' final scores (Student t); the greedy
columns are empty unless the run evaluated greedily (``--eval-every``)."""

SWEEP_RECORD = "sweep.json"
_NAME_MAX = 200
_LOG_SPAN = 100.0  # a positive numeric grid spanning this factor or more is drawn on log axes


# -- parsing the command line ------------------------------------------------------------
def split_values(text: str) -> list[str]:
    """``v1,v2,...`` split at the commas outside brackets: ``[1,0.1,1],[1,0.2,1]`` is two
    vector values. ``UserError`` for unbalanced brackets or an empty value."""
    out, depth, current = [], 0, []
    for ch in text:
        if ch in "[(":
            depth += 1
        elif ch in "])":
            depth -= 1
            if depth < 0:
                raise ValueError("unbalanced brackets")
        if ch == "," and depth == 0:
            out.append("".join(current).strip())
            current = []
        else:
            current.append(ch)
    if depth != 0:
        raise ValueError("unbalanced brackets")
    out.append("".join(current).strip())
    if any(not v for v in out):
        raise ValueError("an empty value")
    return out


def parse_grid(text: str, option: str = "--grid") -> tuple[str, list[str]]:
    """``key=v1,v2,...`` → (key, [value texts]); a malformed one is a one-line ``UserError``."""
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", key):
        raise UserError(
            f"{option} expects key=v1,v2,... (vectors in brackets: key=[1,2],[3,4]), got {text!r}"
        )
    try:
        return key, split_values(values)
    except ValueError as exc:
        raise UserError(f"{option} {text!r}: {exc}; expected key=v1,v2,...") from None


@dataclass(frozen=True)
class RandomRange:
    """``--random key=lo:hi[:log]``: values drawn uniformly (log-uniformly) in [lo, hi]."""

    key: str
    low: float
    high: float
    log: bool = False


def parse_random(text: str) -> RandomRange:
    """``key=lo:hi`` or ``key=lo:hi:log`` → ``RandomRange``; malformed: one-line ``UserError``."""
    key, sep, rest = text.partition("=")
    parts = rest.split(":")
    usage = f"--random expects key=lo:hi or key=lo:hi:log, got {text!r}"
    if not sep or not key.strip() or len(parts) not in (2, 3):
        raise UserError(usage)
    if len(parts) == 3 and parts[2].strip() != "log":
        raise UserError(usage)
    try:
        low, high = float(parts[0]), float(parts[1])
    except ValueError:
        raise UserError(usage) from None
    log = len(parts) == 3
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise UserError(f"--random {text!r}: needs finite lo < hi")
    if log and low <= 0:
        raise UserError(f"--random {text!r}: a log range needs lo > 0")
    return RandomRange(key.strip(), low, high, log)


# -- the study --------------------------------------------------------------------------
@dataclass(frozen=True)
class Axis:
    """Keys varied together and their value rows (one tuple per position on the axis);
    ``kind``: grid, zip or random; ``log``: drawn on logarithmic axes."""

    kind: str
    keys: tuple[str, ...]
    rows: tuple[tuple[Any, ...], ...]
    log: bool = False


@dataclass(frozen=True)
class Sweep:
    """A sweep as the command line gives it (values as text or typed values)."""

    task: str
    agents: tuple[str, ...]
    grid: Mapping[str, Sequence[Any]] = field(default_factory=dict)
    zipped: Mapping[str, Sequence[Any]] = field(default_factory=dict)
    random: Sequence[RandomRange] = ()
    samples: int = 0
    design: str = "factorial"
    reps: int = 1
    trials: int = 10
    variants: tuple[str, ...] = ("nominal",)
    seed: int = 0
    overrides: Mapping[str, Any] = field(default_factory=dict)
    eval_every: int = 0
    eval_trials: int = 0

    @property
    def keys(self) -> list[str]:
        """Every swept key, in the order given (grid, zip, random)."""
        return [*self.grid, *self.zipped, *(r.key for r in self.random)]


@dataclass(frozen=True, eq=False)
class Point:
    """One agent at one variant and parameter point: its swept ``values`` (typed) and its
    ``run`` (configuration and folder)."""

    agent: str
    variant: str
    values: dict[str, Any]
    run: Run

    @property
    def folder(self) -> Path:
        return self.run.out


def _check_shape(sweep: Sweep) -> None:
    if not sweep.agents:
        raise UserError("--agent names no agent")
    if sweep.design not in DESIGNS:
        raise UserError(f"unknown design {sweep.design!r}; accepted: {', '.join(DESIGNS)}")
    keys = sweep.keys
    dup = next((k for k in keys if keys.count(k) > 1), None)
    if dup is not None:
        raise UserError(f"parameter {dup} is swept twice (in --grid, --zip or --random)")
    overlap = next((k for k in keys if k in sweep.overrides), None)
    if overlap is not None:
        raise UserError(f"parameter {overlap} is both swept and fixed with --set")
    if sweep.zipped and len({len(v) for v in sweep.zipped.values()}) > 1:
        lengths = ", ".join(f"{k}: {len(v)}" for k, v in sweep.zipped.items())
        raise UserError(f"--zip lists must have the same length ({lengths})")
    if sweep.random and sweep.samples < 1:
        raise UserError("--random needs --samples N (N >= 1)")
    if sweep.samples and not sweep.random:
        raise UserError("--samples needs --random key=lo:hi")
    if sweep.random and sweep.design == "one-at-a-time":
        raise UserError("--random cannot be combined with --one-at-a-time")
    if sweep.eval_every < 0 or sweep.eval_trials < 0:
        raise UserError("--eval-every and --eval-trials must be at least 0")
    if sweep.eval_every > 0 and sweep.eval_trials < 1:
        raise UserError("--eval-every needs --eval-trials of at least 1")


def _declared(agent: str, key: str) -> Param:
    cls = agent_class(agent)
    if key not in cls.params:
        valid = ", ".join(sorted(cls.params)) or "(none)"
        raise UserError(f"agent {agent} has no parameter {key!r}; valid keys: {valid}")
    return cls.params[key]


def _numeric_range(agent: str, r: RandomRange, task) -> Param:
    p = _declared(agent, r.key)
    if p.kind not in ("int", "float"):
        raise UserError(
            f"--random {r.key}: agent {agent}'s {r.key} is a {p.kind}, not a number; use --grid"
        )
    for bound in (r.low, r.high):  # both ends within the declared limits
        whole = p.kind == "int" and float(bound).is_integer()
        p.convert(r.key, int(bound) if whole else bound, task)
    return p


def _draw(sweep: Sweep, params: dict[str, Param]) -> list[tuple[Any, ...]]:
    """``samples`` rows of the random keys; row i depends only on the seed, i and the
    ranges (the same command draws the same points)."""
    rng = np.random.default_rng(np.random.SeedSequence(sweep.seed, spawn_key=(0x5EEB,)))
    u = rng.random((sweep.samples, len(sweep.random)))
    rows = []
    for i in range(sweep.samples):
        row = []
        for j, r in enumerate(sweep.random):
            if r.log:
                x = math.exp(math.log(r.low) + u[i, j] * (math.log(r.high) - math.log(r.low)))
            else:
                x = r.low + u[i, j] * (r.high - r.low)
            row.append(round(x) if params[r.key].kind == "int" else float(f"{x:.6g}"))
        rows.append(tuple(row))
    return rows


def _is_log(values: Sequence[Any]) -> bool:
    nums = [v for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)]
    return len(nums) == len(values) >= 3 and min(nums) > 0 and max(nums) / min(nums) >= _LOG_SPAN


def axes_for(sweep: Sweep, agent: str, spec) -> list[Axis]:
    """The design's axes for ``agent`` with typed, checked values (``UserError`` otherwise)."""
    axes = []
    for key, values in sweep.grid.items():
        p = _declared(agent, key)
        rows = tuple((p.convert(key, v, spec),) for v in values)
        axes.append(Axis("grid", (key,), rows, _is_log([r[0] for r in rows])))
    if sweep.zipped:
        keys = tuple(sweep.zipped)
        cols = [[_declared(agent, k).convert(k, v, spec) for v in sweep.zipped[k]] for k in keys]
        axes.append(Axis("zip", keys, tuple(zip(*cols, strict=True)), False))
    if sweep.random:
        params = {r.key: _numeric_range(agent, r, spec) for r in sweep.random}
        rows = tuple(
            tuple(
                params[r.key].convert(r.key, x, spec)
                for r, x in zip(sweep.random, row, strict=True)
            )
            for row in _draw(sweep, params)
        )
        log = len(sweep.random) == 1 and sweep.random[0].log
        axes.append(Axis("random", tuple(r.key for r in sweep.random), rows, log))
    return axes


def _assignments(sweep: Sweep, axes: list[Axis], base: dict[str, Any]) -> list[dict[str, Any]]:
    """The design's points as {key: value} over every swept key."""
    keys = sweep.keys
    if sweep.design == "one-at-a-time":
        points = [{k: base[k] for k in keys}]
        for axis in axes:
            for row in axis.rows:
                points.append({k: base[k] for k in keys} | dict(zip(axis.keys, row, strict=True)))
        return points
    out = []
    for combo in itertools.product(*(axis.rows for axis in axes)):
        point: dict[str, Any] = {}
        for axis, row in zip(axes, combo, strict=True):
            point.update(zip(axis.keys, row, strict=True))
        out.append(point)
    return out


def value_text(value: Any) -> str:
    """A parameter value as it appears in folder names and ``sweep.csv``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.12g}"
    if isinstance(value, (list, tuple)):
        return ",".join(value_text(v) for v in value)
    return str(value)


def point_folder(out: Path, agent: str, variant: str, values: Mapping[str, Any]) -> Path:
    """``out/AGENT[@VARIANT]/KEY=VALUE_...`` (``default`` when nothing is swept; a name
    longer than 200 characters is cut and ends in a digest of the whole)."""
    name = "_".join(f"{k}={value_text(v)}" for k, v in values.items()) or "default"
    name = re.sub(r"[^A-Za-z0-9_.,=+-]", "-", name)
    if len(name) > _NAME_MAX:  # file systems allow 255 bytes: keep a prefix and a digest
        from lrsel.runs import digest

        name = f"{name[: _NAME_MAX - 17]}~{digest(name)}"
    group = agent if variant == "nominal" else f"{agent}@{variant}"
    return Path(out) / group / name


def _run_config(sweep: Sweep, agent: str, params: dict, variant: str) -> RunConfig:
    return RunConfig(
        sweep.task, agent, params, variant, sweep.trials, sweep.reps, sweep.seed,
        eval_every=sweep.eval_every, eval_trials=sweep.eval_trials,
    )  # fmt: skip


def plan(sweep: Sweep, out: Path) -> list[Point]:
    """Every point of ``sweep`` with its run folder under ``out``; every value is checked
    (types, limits, that the agent can be built with it) and nothing is created. Bad input
    is a one-line ``UserError``."""
    from lrsel.spec import load_spec

    if sweep.reps < 1 or sweep.trials < 1:
        raise UserError("--reps and --trials must be at least 1")
    _check_shape(sweep)
    spec = load_spec(sweep.task)
    points: dict[Path, Point] = {}
    for agent in sweep.agents:
        cls = agent_class(agent)
        if sweep.eval_trials and cls.greedy_action is Agent.greedy_action:
            raise UserError(f"agent {agent} has no greedy action to evaluate; drop --eval-*")
        base = cls.resolve_params(spec, sweep.overrides)
        axes = axes_for(sweep, agent, spec)
        for values in _assignments(sweep, axes, base):
            params = cls.resolve_params(spec, {**sweep.overrides, **values})
            for variant in sweep.variants:
                folder = point_folder(out, agent, variant, values)
                if folder in points:  # the base point of a one-at-a-time design, again
                    if points[folder].run.config.params != params:
                        raise UserError(f"two points would share the folder {folder}")
                    continue
                config = _run_config(sweep, agent, params, variant)
                points[folder] = Point(agent, variant, dict(values), Run(config, folder))
    _build_each_value(sweep, spec, list(points.values()))
    return list(points.values())


def _build_each_value(sweep: Sweep, spec, points: list[Point]) -> None:
    """Build the agent of every point that brings a swept value not built before (the
    first point of each agent, then one per new grid or zip value), so that a value the
    agent's constructor rejects fails before anything runs. Random values were checked
    against their limits; building each of hundreds of random points would take minutes."""
    drawn = {r.key for r in sweep.random}
    seen: set[tuple[str, str, str]] = set()
    for point in points:
        pairs = {(point.agent, k, value_text(v)) for k, v in point.values.items() if k not in drawn}
        first = not any(a == point.agent for a, _, _ in seen)
        if first or pairs - seen:
            agent_class(point.agent).build(spec, point.run.config.params, 0)
            seen |= pairs | {(point.agent, "", "")}


# -- running ----------------------------------------------------------------------------
@dataclass
class SweepResult:
    """What ``run_sweep`` did: the points, the rows of ``sweep.csv`` and the failures
    (job key → reason) of this run."""

    points: list[Point]
    rows: list[dict[str, Any]]
    failures: dict
    skipped: int = 0
    finished: int = 0


def sweep_record(sweep: Sweep, points: list[Point], out: Path, axes: dict) -> dict[str, Any]:
    return {
        "format": "lrsel-sweep/1",
        "task": sweep.task,
        "agents": list(sweep.agents),
        "variants": list(sweep.variants),
        "design": sweep.design,
        "keys": sweep.keys,
        "axes": axes,
        "reps": sweep.reps,
        "trials": sweep.trials,
        "seed": sweep.seed,
        "set": {k: value_text(v) for k, v in sweep.overrides.items()},
        "eval_every": sweep.eval_every,
        "eval_trials": sweep.eval_trials,
        "points": [
            {
                "agent": p.agent,
                "variant": p.variant,
                "values": {k: value_text(v) for k, v in p.values.items()},
                "folder": str(p.folder.relative_to(out)),
                "fingerprint": p.run.fingerprint,
            }
            for p in points
        ],
    }


def _axes_record(sweep: Sweep, spec) -> dict[str, list[dict]]:
    out = {}
    for agent in sweep.agents:
        out[agent] = [
            {
                "kind": a.kind,
                "keys": list(a.keys),
                "values": [[value_text(v) for v in row] for row in a.rows],
                "log": a.log,
            }
            for a in axes_for(sweep, agent, spec)
        ]
    return out


def run_sweep(
    sweep: Sweep,
    out: Path,
    workers: int | None = None,
    backend=None,
    progress: bool = True,
) -> SweepResult:
    """Plan, check and run (or continue) ``sweep`` in ``out``; write every point's summary,
    ``sweep.csv`` and ``sweep.json``. ``backend``: a ``lrsel.jobs.Backend``, or a callable
    without arguments that makes one once every check has passed (and is closed at the
    end); default: local processes, ``workers`` of them. Raises ``lrsel.jobs.RunStopped``
    on SIGINT/SIGTERM with the finished repetitions kept (running it again continues)."""
    from lrsel.jobs import Job, JobRunner
    from lrsel.records import check_writable
    from lrsel.runs import write_summary
    from lrsel.spec import load_spec

    out = Path(out)
    points = plan(sweep, out)
    # repetition-major: a sweep stopped part-way has every point at about as many reps
    jobs = [Job(p.run, rep) for rep in range(sweep.reps) for p in points]
    _check_same_sweep(sweep, out)
    JobRunner.check(jobs)
    check_writable(out)
    record = sweep_record(sweep, points, out, _axes_record(sweep, load_spec(sweep.task)))
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / SWEEP_RECORD, record)
    made = callable(backend) and not hasattr(backend, "submit")
    if made:  # a factory: the backend (e.g. a Ray instance) starts only after every check
        backend = backend()
    try:
        outcome = JobRunner(workers, progress, desc="sweep", backend=backend).run(jobs)
    finally:
        if made and backend is not None:
            backend.close()
    summaries = [write_summary(p.run) for p in points]
    rows = sweep_rows(sweep.keys, points, summaries, out)
    columns = sweep_columns(sweep.keys)
    write_csv(out / "sweep.csv", columns, [[row[c] for c in columns] for row in rows])
    return SweepResult(points, rows, outcome.failures, outcome.skipped, outcome.finished)


def _check_same_sweep(sweep: Sweep, out: Path) -> None:
    """``UserError`` if ``out`` holds a sweep of another task, trial count or seed (a sweep
    may be continued with more repetitions, points or agents, not changed otherwise)."""
    import json

    path = Path(out) / SWEEP_RECORD
    if not path.is_file():
        if Path(out).is_dir() and any(Path(out).iterdir()):
            raise UserError(f"{out} is not empty and holds no {SWEEP_RECORD}; choose another --out")
        return
    try:
        old = json.loads(path.read_text())
        same = {k: old[k] for k in ("task", "trials", "seed")}
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise UserError(f"{path} is damaged ({exc}); choose another --out") from None
    new = {"task": sweep.task, "trials": sweep.trials, "seed": sweep.seed}
    differs = [k for k in new if same[k] != new[k]]
    if differs:
        raise UserError(
            f"{out} holds another sweep (differs in: {', '.join(differs)}); choose another --out"
        )


def sweep_columns(keys: Sequence[str]) -> list[str]:
    """The header of ``sweep.csv`` for swept ``keys``."""
    return [*SWEEP_COLUMNS[:2], *keys, *SWEEP_COLUMNS[2:]]


def _final_normalised(point: Point, summary: dict) -> tuple[Any, Any]:
    """95 % CI of the final normalised score over the point's finished repetitions."""
    if summary.get("final_normalised_score") is None or len(summary["repetitions"]) < 2:
        return "", ""
    from lrsel.analysis import mean_ci, read_repetitions
    from lrsel.experiment import normalised_returns
    from lrsel.reference.compute import cached_reference

    ref = cached_reference(point.run.config.task, point.variant)
    reps = read_repetitions(point.folder, summary["repetitions"], point.run.config.trials)
    score = normalised_returns(reps["return"], ref)
    tail = max(1, int(round(0.1 * score.shape[1])))
    _, lo, hi = mean_ci(score[:, -tail:].mean(axis=1))
    return float(lo), float(hi)


def _greedy(summary: dict) -> tuple[Any, Any]:
    """The final greedy return and its normalised score, when the run evaluated greedily
    (the summary's ``greedy_return`` and ``greedy_normalised_score``; empty otherwise)."""
    ret, score = summary.get("greedy_return"), summary.get("greedy_normalised_score")
    return ("" if ret is None else ret), ("" if score is None else score)


def sweep_rows(
    keys: Sequence[str], points: list[Point], summaries: list[dict], out: Path
) -> list[dict[str, Any]]:
    """One ``sweep.csv`` row (as a dict over ``sweep_columns(keys)``) per point."""
    rows = []
    for point, s in zip(points, summaries, strict=True):
        has = "final_return" in s
        lo, hi = s["final_return_ci95"] if has else ("", "")
        nlo, nhi = _final_normalised(point, s) if has else ("", "")
        greedy_return, greedy_score = _greedy(s)
        row = {
            "agent": point.agent,
            "variant": point.variant,
            **{k: value_text(point.values[k]) for k in keys},
            "reps": len(s["repetitions"]),
            "failed_reps": len(s["failed_repetitions"]),
            "trials": point.run.config.trials,
            "final_return": s.get("final_return", ""),
            "final_return_ci95_low": lo,
            "final_return_ci95_high": hi,
            "final_normalised_score": s.get("final_normalised_score", ""),
            "final_normalised_ci95_low": nlo,
            "final_normalised_ci95_high": nhi,
            "trials_to_90pct": s.get("trials_to_90pct", ""),
            "interaction_s_to_90pct": s.get("interaction_s_to_90pct", ""),
            "final_success_rate": s.get("final_success_rate", ""),
            "greedy_return": greedy_return,
            "greedy_normalised_score": greedy_score,
            "folder": str(point.folder.relative_to(out)),
        }
        rows.append({k: ("" if isinstance(v, float) and math.isnan(v) else v)
                     for k, v in row.items()})  # fmt: skip
    return rows


def read_sweep_csv(path: Path) -> list[dict[str, str]]:
    """The rows of a ``sweep.csv``."""
    with open(path, newline="") as f:
        return list(csv.DictReader(f))
