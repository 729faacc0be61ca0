"""Reading results back: run folders, and folders of run folders, as tidy tables.

A *run folder* is what ``lrsel run`` writes (``run.json``, ``rep-RRR.csv``, ...; see
``lrsel.runs``); a folder holding run folders anywhere beneath it (a sweep, a mismatch
protocol, a folder of your runs) stands for all of them.

``load_run(path)`` returns one run's table and ``load_runs(paths)`` the tables of every run
found under the paths, concatenated: one row per trial (``table="trials"``: the learning
trials of ``rep-RRR.csv``), per greedy evaluation trial (``"eval"``: ``eval-RRR.csv``) or
per trial of the aggregate over repetitions (``"aggregate"``). Each row carries the
identity columns (task, variant, agent, rep, seed) and ``run``, the run folder, which tells
apart runs of one agent that differ only in their parameters (the points of a sweep).
Values are typed: ``int`` for counts, flags and numbers (trial, steps, success, rep, ...),
``float`` for returns and times, ``str`` for names, ``None`` where a field is empty (a
metric not defined for that trial, e.g. ``swings`` of a trial that never came near the top).

``format``: ``"rows"`` (default, no dependency) a list of dicts; ``"numpy"`` a NumPy
structured array (``None`` becomes NaN; a column with ``None`` is float); ``"pandas"`` a
``pandas.DataFrame`` (pandas is optional: ``pip install pandas``).

Only the repetitions a run's ``summary.json`` aggregated are read (all files when it has
none, e.g. an interrupted run).

Example::

    from lrsel.results import load_runs
    rows = load_runs(["runs/a", "runs/sweep"])            # list of dicts
    df = load_runs("runs/sweep", format="pandas")          # tidy DataFrame
    df.groupby(["run", "trial"])["return"].mean()

``compare_rows(paths)`` is the table of ``lrsel compare``: one row per run (see
``COMPARE_COLUMNS``), computed from the CSV files.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lrsel.errors import UserError

__all__ = [
    "COMPARE_COLUMNS",
    "TABLES",
    "compare_markdown",
    "compare_rows",
    "find_runs",
    "load_run",
    "load_runs",
    "run_info",
    "to_numpy",
    "to_pandas",
]

TABLES = {
    "trials": "rep-[0-9][0-9][0-9].csv",
    "eval": "eval-[0-9][0-9][0-9].csv",
    "aggregate": "aggregate.csv",
}
INT_COLUMNS = frozenset(
    ("trial", "eval_trial", "steps", "terminated", "success", "reached_top", "swings",
     "actor_updates", "diverged", "rep", "seed")
)  # fmt: skip
STR_COLUMNS = frozenset(("task", "variant", "agent", "run"))
COMPARE_COLUMNS = (
    "run", "label", "task", "variant", "agent", "seed", "differs", "reps", "trials",
    "final_return", "final_return_ci95_low", "final_return_ci95_high",
    "final_normalised_score", "trials_to_90pct", "interaction_s_to_90pct",
    "final_success_rate", "greedy_return", "greedy_return_ci95_low", "greedy_return_ci95_high",
    "greedy_normalised_score", "greedy_success_rate", "diverged_repetitions",
    "normalised_score_reason",
)  # fmt: skip
"""One row per run: the summary figures of ``lrsel.analysis.learning_summary`` (final
return over the last 10 % of trials with its 95 % t interval, trials and interaction
seconds to 90 % of the learning, success rate over the last 10 % of trials), the normalised
scores (``None`` with a reason when there is no reference), the greedy evaluation after the
last learning trial (``None`` when the run has none) and ``differs``: the agent parameters
in which this run differs from the others compared."""


def _is_run(folder: Path) -> bool:
    if any(folder.glob("rep-[0-9][0-9][0-9].csv")):
        return True
    try:
        record = json.loads((folder / "run.json").read_text())
        return record["configuration"]["kind"] in ("learn", "learn-save-agent", "evaluate")
    except (OSError, ValueError, KeyError, TypeError):
        return False


def find_runs(paths: Path | str | Iterable[Path | str]) -> list[Path]:
    """The run folders among ``paths`` and beneath them (sorted within each path); a
    ``UserError`` for a path that is not a folder or holds no run."""
    paths = [paths] if isinstance(paths, (str, Path)) else list(paths)
    found: list[Path] = []
    for p in map(Path, paths):
        if not p.is_dir():
            raise UserError(f"{p} is not a folder")
        if _is_run(p):
            runs = [p]
        else:
            candidates = {
                f.parent for pattern in ("run.json", "rep-*.csv") for f in p.rglob(pattern)
            }
            runs = sorted(f for f in candidates if _is_run(f))
        if not runs:
            raise UserError(f"{p} holds no run folder (no rep-*.csv or run.json of a run)")
        found += [r for r in runs if r not in found]
    return found


def run_info(run: Path) -> dict[str, Any]:
    """What a run folder says about itself: its ``summary.json`` (``summary``, None without
    one), the first repetition record (``record``), the repetitions to read (``reps``)
    and its control period in s (``period``)."""
    run = Path(run)
    summary = _read_json(run / "summary.json")
    rep_files = sorted(run.glob("rep-[0-9][0-9][0-9].csv"))
    reps = summary.get("repetitions") if isinstance(summary, dict) else None
    if not isinstance(reps, list) or not all(type(r) is int for r in reps):
        reps = [int(f.name[4:7]) for f in rep_files]
    record = None
    for r in reps:
        record = _read_json(run / f"rep-{r:03d}.json")
        if isinstance(record, dict):
            break
    period = None
    if isinstance(summary, dict) and "control_period_s" in summary:
        period = float(summary["control_period_s"])
    elif isinstance(record, dict):
        resolved = (record.get("variant") or {}).get("resolved") or {}
        period = float(resolved.get("control_period", record["task"]["control_period"]))
    return {"summary": summary, "record": record, "reps": reps, "period": period}


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as exc:
        raise UserError(f"{path} is damaged ({type(exc).__name__}: {exc})") from None


def _typed(key: str, text: str) -> Any:
    if text == "":
        return None
    if key in STR_COLUMNS:
        return text
    if key in INT_COLUMNS:
        value = float(text)
        return int(value) if value.is_integer() else value
    return float(text)


def _read_table(path: Path, run: str) -> list[dict[str, Any]]:
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        return [{k: _typed(k, v) for k, v in row.items()} | {"run": run} for row in rows]
    except (OSError, ValueError, csv.Error) as exc:
        raise UserError(f"{path} is damaged ({exc})") from None


def load_run(path: Path | str, table: str = "trials", format: str = "rows"):
    """One run folder's ``table`` (``trials``, ``eval`` or ``aggregate``) as ``format``
    (``rows``, ``numpy`` or ``pandas``); see the module docstring."""
    if table not in TABLES:
        raise UserError(f"unknown table {table!r}; accepted: {', '.join(TABLES)}")
    path = Path(path)
    if not path.is_dir() or not _is_run(path):
        raise UserError(f"{path} is not a run folder (no rep-*.csv files)")
    if table == "aggregate":
        files = [path / "aggregate.csv"] if (path / "aggregate.csv").is_file() else []
    else:
        prefix = "rep" if table == "trials" else "eval"
        files = [path / f"{prefix}-{r:03d}.csv" for r in run_info(path)["reps"]]
        files = [f for f in files if f.is_file()]
    rows = [row for f in files for row in _read_table(f, str(path))]
    return _as(rows, format)


def load_runs(
    paths: Path | str | Iterable[Path | str], table: str = "trials", format: str = "rows"
):
    """The ``table`` of every run folder under ``paths`` (``find_runs``), concatenated."""
    rows = [row for run in find_runs(paths) for row in load_run(run, table)]
    return _as(rows, format)


def _as(rows: list[dict[str, Any]], format: str):
    if format == "rows":
        return rows
    if format == "numpy":
        return to_numpy(rows)
    if format == "pandas":
        return to_pandas(rows)
    raise UserError(f"unknown format {format!r}; accepted: rows, numpy, pandas")


def _columns(rows: list[dict[str, Any]]) -> list[str]:
    return list(dict.fromkeys(k for row in rows for k in row))


def to_numpy(rows: list[dict[str, Any]]) -> np.ndarray:
    """A structured array of ``rows``: strings as text fields, ints as int64 where no value
    is missing, everything else float64 with NaN for ``None``."""
    columns = _columns(rows)
    fields, data = [], []
    for c in columns:
        values = [row.get(c) for row in rows]
        if c in STR_COLUMNS or any(isinstance(v, str) for v in values):
            texts = ["" if v is None else str(v) for v in values]
            fields.append((c, f"U{max((len(t) for t in texts), default=1) or 1}"))
            data.append(texts)
        elif values and all(isinstance(v, int) for v in values):
            fields.append((c, "i8"))
            data.append(values)
        else:
            fields.append((c, "f8"))
            data.append([math.nan if v is None else float(v) for v in values])
    return np.array(list(zip(*data, strict=True)) if rows else [], dtype=fields)


def to_pandas(rows: list[dict[str, Any]]):
    """A ``pandas.DataFrame`` of ``rows`` (pandas is optional)."""
    try:
        import pandas as pd
    except ImportError:
        raise UserError("format='pandas' needs pandas (pip install pandas)") from None
    return pd.DataFrame(rows, columns=_columns(rows))


# -- the comparison table ------------------------------------------------------------------
def _run_figures(run: Path) -> dict[str, Any]:
    """The summary figures of one run, computed from its CSV files (the same functions
    that write ``summary.json``)."""
    from lrsel.analysis import learning_summary, read_repetitions
    from lrsel.experiment import RunConfig, greedy_summary, normalised_summary
    from lrsel.runs import metrics_summary

    info = run_info(run)
    record = info["record"]
    if record is None or info["period"] is None:
        raise UserError(f"{run}: no readable rep-*.json record of a finished repetition")
    evaluation = record.get("evaluation") or {}
    config = RunConfig(
        record["task"]["name"], record["agent"]["name"], record["agent"]["params"],
        record["variant"]["name"], int(record["trials"]), len(info["reps"]),
        int(record["seed"]), int(evaluation.get("every", 0)), int(evaluation.get("trials", 0)),
    )  # fmt: skip
    reps = read_repetitions(run, info["reps"], config.trials)
    out = {"config": config} | learning_summary(reps, info["period"])
    out |= normalised_summary(reps, config) | metrics_summary(reps)
    evals = [run / f"eval-{r:03d}.csv" for r in info["reps"]]
    if config.eval_trials > 0 and all(f.is_file() for f in evals):
        rows = [row for r, f in zip(info["reps"], evals, strict=True) for row in _read_table(f, "")]
        fields = ("trial", "eval_trial", "return", "discounted_return", "steps", "terminated",
                  "success", "rep")  # fmt: skip
        array = np.array(
            [tuple(float(row[k]) for k in fields) for row in rows],  # the fields it reads
            dtype=[(k, "f8") for k in fields],
        )
        out |= greedy_summary(array, config)
    return out


def _differs(configs: list) -> list[str]:
    """Per run: ``key=value`` of the agent parameters that are not the same in all runs."""
    keys = sorted({k for c in configs for k in c.params})
    varying = [k for k in keys if len({json.dumps(c.params.get(k)) for c in configs}) > 1]
    return ["; ".join(f"{k}={_short(c.params.get(k))}" for k in varying) for c in configs]


def _short(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, list):
        return "[" + ",".join(_short(v) for v in value) + "]"
    return str(value)


def compare_rows(
    paths: Path | str | Iterable[Path | str], labels: Sequence[str] | None = None
) -> list[dict[str, Any]]:
    """One row of ``COMPARE_COLUMNS`` per run folder under ``paths``; ``labels`` (one per
    run) replace the default label: agent, the variant when not nominal, and the
    parameters that differ."""
    runs = find_runs(paths)
    if labels is not None and len(labels) != len(runs):
        raise UserError(f"--labels needs {len(runs)} names (one per run), got {len(labels)}")
    figures = [_run_figures(r) for r in runs]
    differs = _differs([f["config"] for f in figures])
    rows = []
    for i, (run, f, diff) in enumerate(zip(runs, figures, differs, strict=True)):
        c = f["config"]
        label = c.agent + ("" if c.variant == "nominal" else f" ({c.variant})")
        label += f" {diff}" if diff else ""
        lo, hi = f["final_return_ci95"]
        glo, ghi = f.get("greedy_return_ci95", (None, None))
        rows.append({
            "run": str(run), "label": labels[i] if labels else label,
            "task": _task_name(c.task), "variant": c.variant, "agent": c.agent, "seed": c.seed,
            "differs": diff, "reps": f["reps"], "trials": f["trials"],
            "final_return": f["final_return"], "final_return_ci95_low": lo,
            "final_return_ci95_high": hi,
            "final_normalised_score": f["final_normalised_score"],
            "trials_to_90pct": f["trials_to_90pct"],
            "interaction_s_to_90pct": f["interaction_s_to_90pct"],
            "final_success_rate": f["final_success_rate"],
            "greedy_return": f.get("greedy_return"), "greedy_return_ci95_low": glo,
            "greedy_return_ci95_high": ghi,
            "greedy_normalised_score": f.get("greedy_normalised_score"),
            "greedy_success_rate": f.get("greedy_success_rate"),
            "diverged_repetitions": f.get("diverged_repetitions"),
            "normalised_score_reason": f["normalised_score_reason"],
        })  # fmt: skip
    if labels is None:  # the same label twice: name the runs by their folders
        names = [r["label"] for r in rows]
        for r in rows:
            if names.count(r["label"]) > 1:
                r["label"] = f"{r['label']} [{Path(r['run']).name}]"
    return [{k: _finite(v) for k, v in row.items()} for row in rows]


def _task_name(task: str) -> str:
    from lrsel.spec import load_spec

    return load_spec(task).name


def _finite(value: Any) -> Any:
    return None if isinstance(value, float) and not math.isfinite(value) else value


def _cell(value: Any, fmt: str = ".1f") -> str:
    if value is None:
        return "n/a"
    return format(value, fmt) if isinstance(value, float) else str(value)


def compare_markdown(rows: list[dict[str, Any]]) -> str:
    """The comparison as a Markdown table (returns in the task's reward units)."""
    head = ("run", "reps × trials", "final return (95 % CI)", "normalised score",
            "90 % after trial (interaction)", "success", "greedy return (95 % CI)",
            "greedy score", "greedy success")  # fmt: skip
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:

        def ci(v, lo, hi):
            return _cell(v) + (f" ({_cell(lo)} .. {_cell(hi)})" if lo is not None else "")

        cells = (
            r["label"], f"{r['reps']} × {r['trials']}",
            ci(r["final_return"], r["final_return_ci95_low"], r["final_return_ci95_high"]),
            _cell(r["final_normalised_score"], ".3f"),
            f"{r['trials_to_90pct']} ({r['interaction_s_to_90pct']:.0f} s)",
            _percent(r["final_success_rate"]),
            ci(r["greedy_return"], r["greedy_return_ci95_low"], r["greedy_return_ci95_high"]),
            _cell(r["greedy_normalised_score"], ".3f"), _percent(r["greedy_success_rate"]),
        )  # fmt: skip
        lines.append("| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |")
    notes = sorted({r["normalised_score_reason"] for r in rows if r["normalised_score_reason"]})
    lines += [""] + [f"Normalised score n/a: {n}" for n in notes] if notes else []
    return "\n".join(lines) + "\n"


def _percent(value: float | None) -> str:
    return "n/a" if value is None else f"{100 * value:.0f} %"
