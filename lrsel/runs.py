"""Run folders: one configuration per folder, its repetitions, and what a rerun continues.

A ``Run`` is one configuration (``RunConfig`` and what its repetitions do, ``kind``) and the
folder its repetitions are written to:

* ``run.json`` records the configuration in full and its fingerprint, a sha256 of what
  determines the results: the kind, the task (without descriptions and other variants), the
  compiled variant model, the resolved variant effects, the agent and its parameters, the
  trials, the seed and, for evaluations, the fingerprint of the trained run. Not in it: the
  number of repetitions (repetition r's seeds do not depend on it, so ``--reps`` may grow or
  shrink), ``--workers``, package versions (recorded beside it);
* repetition r writes ``rep-RRR.agent`` (kind ``learn-save-agent``), ``rep-RRR.csv`` (one
  row per trial: ``lrsel.experiment.CSV_COLUMNS``), with greedy evaluation
  ``eval-RRR.csv`` (``EVAL_CSV_COLUMNS``) and last ``rep-RRR.json``, its record with the
  fingerprint. A repetition is *finished* when its JSON carries the folder's fingerprint,
  its CSV has one row per trial, its evaluation CSV one row per evaluation trial and its
  agent file exists; a failed one leaves ``rep-RRR.failed.json`` with the reason instead.
* ``aggregate.csv`` (per trial, over the repetitions) and ``summary.json`` (strict JSON: a
  value that is not defined, such as the interval of one repetition, is ``null``).

Every CSV row carries the identity columns (task, variant, agent, rep, seed; ``rep`` is
empty in ``aggregate.csv``), so files of many runs concatenate into one tidy table
(``lrsel.results``).

``check_folder`` refuses a folder that holds another configuration (one line naming what
differs) before anything is created; finished repetitions are never rewritten; only
finished repetitions r < ``reps`` are aggregated, so a file of another configuration never
is.
"""

from __future__ import annotations

import csv
import hashlib
import json
import time
from dataclasses import dataclass
from functools import cache, cached_property
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from lrsel.agents import agent_class
from lrsel.analysis import (
    AGGREGATE_COLUMNS,
    aggregate,
    first_trial_with,
    learning_summary,
    read_repetitions,
)
from lrsel.errors import UserError
from lrsel.experiment import (
    CSV_COLUMNS,
    EVAL_CSV_COLUMNS,
    IDENTITY_COLUMNS,
    RunConfig,
    greedy_summary,
    has_greedy_action,
    identity,
    normalised_summary,
)
from lrsel.records import (
    atomic_write_bytes,
    check_writable,
    json_text,
    machine_description,
    package_versions,
    strict,
    write_csv,
    write_json,
)
from lrsel.spec import load_spec
from lrsel.variants import describe_variant, resolve_variant

KINDS = {
    "learn": "learn from scratch",
    "learn-save-agent": "learn from scratch and keep the learned agent (rep-RRR.agent)",
    "evaluate": "evaluate the agents of a trained run greedily (no exploration, no learning)",
}
RECORD = "run.json"
RESULTS_FORMAT = 2
"""Version of the files a repetition writes (2: identity and metric columns, trials from 1,
evaluation files); part of the fingerprint, so a folder of older files is not continued."""


def digest(data: Any) -> str:
    """sha256 (16 hex digits) of ``data`` as canonical JSON."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@cache
def model_sha256(task: str, variant: str) -> str:
    """sha256 of the MJCF of ``task`` with the model edits of ``variant``."""
    spec = load_spec(task)
    model = mujoco.MjSpec.from_file(str(spec.model))
    resolve_variant(spec, variant).edit(model)
    return hashlib.sha256(model.to_xml().encode()).hexdigest()


def _plain(data: Any) -> Any:
    """``data`` as it reads back from lrsel's strict JSON (tuples become lists, inf null, ...)."""
    return json.loads(json_text(data))


@dataclass(frozen=True, eq=False)
class Run:
    """One configuration and the folder its repetitions go to (see the module docstring).
    ``trained``: for kind ``evaluate``, the ``learn-save-agent`` run whose agents are used."""

    config: RunConfig
    out: Path
    kind: str = "learn"
    trained: Run | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"unknown run kind {self.kind!r}; accepted: {', '.join(KINDS)}")
        if (self.kind == "evaluate") != (self.trained is not None):
            raise ValueError("an evaluate run, and only one, needs the trained run")
        if self.trained is not None and self.trained.kind != "learn-save-agent":
            raise ValueError("the trained run of an evaluation must keep its agents")
        if self.kind == "evaluate" and self.config.eval_trials > 0:
            raise ValueError("an evaluate run is greedy already: it takes no eval_trials")

    @cached_property
    def configuration(self) -> dict[str, Any]:
        """What determines this run's results, as JSON-ready data."""
        c = self.config
        spec = load_spec(c.task)
        resolved = resolve_variant(spec, c.variant)
        model = mujoco.MjSpec.from_file(str(spec.model))
        resolved.edit(model)
        task = {
            k: v
            for k, v in spec.to_dict().items()
            if k not in ("description", "source", "variants", "agent_defaults", "path")
        }
        record = {
            "kind": self.kind,
            "task": task,
            "model_sha256": model_sha256(c.task, c.variant),
            "variant": {
                "name": c.variant,
                "effects": describe_variant(spec, c.variant)["resolved"],
            },
            "agent": {"name": c.agent, "params": c.params},
            "trials": c.trials,
            "seed": c.seed,
            "results_format": RESULTS_FORMAT,
        }
        if c.eval_trials > 0:
            record["evaluation"] = {"every": c.eval_every, "trials": c.eval_trials}
        if self.trained is not None:
            record["trained"] = self.trained.fingerprint
        return _plain(record)

    @cached_property
    def fingerprint(self) -> str:
        """sha256 of the configuration, without the agent's neutral parameters at their
        defaults (``Param.neutral``: added later, and at that value the agent is the one
        earlier folders were written with)."""
        conf = dict(self.configuration)
        agent = conf["agent"]
        conf["agent"] = {**agent, "params": fingerprinted_params(agent["name"], agent["params"])}
        return digest(conf)

    def path(self, rep: int, suffix: str) -> Path:
        """``out/rep-RRR{suffix}`` (suffix ``.csv``, ``.json``, ``.agent``, ``.failed.json``)."""
        return self.out / f"rep-{rep:03d}{suffix}"

    def eval_path(self, rep: int) -> Path:
        """``out/eval-RRR.csv``: repetition ``rep``'s greedy evaluation trials."""
        return self.out / f"eval-{rep:03d}.csv"

    @cached_property
    def eval_rows(self) -> int:
        """Rows of each repetition's ``eval-RRR.csv`` (0: no evaluation file)."""
        c = self.config
        if c.eval_trials <= 0 or not has_greedy_action(c.agent):
            return 0
        return len(c.evaluation_points()) * c.eval_trials

    def status(self, rep: int) -> str:
        """``finished``, ``missing``, or ``stale`` (files of another configuration or damaged:
        the repetition runs again and replaces them)."""
        try:
            record = json.loads(self.path(rep, ".json").read_text())
        except FileNotFoundError:
            return "missing"
        except (OSError, ValueError):
            return "stale"
        if not isinstance(record, dict) or record.get("fingerprint") != self.fingerprint:
            return "stale"
        try:
            with open(self.path(rep, ".csv")) as f:
                rows = sum(1 for _ in f) - 1
        except OSError:
            return "stale"
        if rows != self.config.trials:
            return "stale"
        if self.config.eval_trials > 0:
            try:
                with open(self.eval_path(rep)) as f:
                    if sum(1 for _ in f) - 1 != self.eval_rows:
                        return "stale"
            except OSError:
                return "stale"
        if self.kind == "learn-save-agent" and not self.path(rep, ".agent").is_file():
            return "stale"
        return "finished"

    def finished_reps(self) -> list[int]:
        """The finished repetitions r < ``config.reps``: the ones that are aggregated."""
        return [r for r in range(self.config.reps) if self.status(r) == "finished"]

    def failures(self) -> dict[int, str]:
        """Repetitions r < ``config.reps`` that are not finished and failed, with the reason."""
        out = {}
        for r in range(self.config.reps):
            path = self.path(r, ".failed.json")
            if path.is_file() and self.status(r) != "finished":
                try:
                    record = json.loads(path.read_text())
                except (OSError, ValueError):
                    continue
                if record.get("fingerprint") == self.fingerprint:
                    out[r] = record["error"]
        return out


def fingerprinted_params(agent: str, params: dict[str, Any]) -> dict[str, Any]:
    """``params`` without the neutral parameters (``Param.neutral``) that are at their
    declared default."""
    declared = agent_class(agent).params
    return {
        k: v
        for k, v in params.items()
        if not (k in declared and declared[k].neutral and v == declared[k].default)
    }


def check_folder(out: Path, fingerprint: str, configuration: dict[str, Any]) -> None:
    """``UserError`` unless ``out`` can take this configuration: it does not exist yet (and
    can be created), or its ``run.json`` holds the same fingerprint. Creates nothing."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UserError(f"output folder {out} is a file, not a folder")
    record_path = out / RECORD
    if record_path.is_file():
        try:
            stored = json.loads(record_path.read_text())
            stored_fingerprint, stored_conf = stored["fingerprint"], stored["configuration"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise UserError(f"{record_path} is damaged ({exc}); choose another --out") from None
        if stored_fingerprint != fingerprint:
            differs = ", ".join(differences(stored_conf, strict(_plain(configuration)))[:4])
            raise UserError(
                f"output folder {out} holds another configuration (differs in: {differs}); "
                "choose another --out, or delete the folder to start again"
            )
    elif out.is_dir() and any(out.glob("rep-*")):
        raise UserError(
            f"output folder {out} holds results without a {RECORD} (written by an older "
            "lrsel?); choose another --out"
        )
    check_writable(out)


def claim_folder(out: Path, fingerprint: str, configuration: dict[str, Any]) -> None:
    """Create ``out`` and its ``run.json`` (after ``check_folder``); an existing record,
    which matched, is left as it is."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if not (out / RECORD).is_file():
        record = {
            "fingerprint": fingerprint,
            "configuration": configuration,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "versions": package_versions(),
            "machine": machine_description(),
        }
        write_json(out / RECORD, record)


def differences(a: Any, b: Any, prefix: str = "") -> list[str]:
    """Dotted keys at which two JSON-like values differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for key in sorted(set(a) | set(b), key=str):
            out += differences(a.get(key), b.get(key), f"{prefix}{key}.")
        return out
    return [] if a == b else [prefix.rstrip(".") or "(everything)"]


def write_repetition(
    run: Run,
    rep: int,
    rows: list[tuple],
    record: dict,
    agent: bytes | None = None,
    evaluations: list[tuple] | None = None,
) -> None:
    """Repetition ``rep``'s files, each row with its identity columns: ``rows`` (of
    ``ROW_COLUMNS``), ``evaluations`` (of ``EVAL_ROW_COLUMNS``, written when the run
    evaluates); the JSON, which marks the repetition finished, last."""
    ident = identity(run.config, rep)
    if agent is not None:
        atomic_write_bytes(run.path(rep, ".agent"), agent)
    write_csv(run.path(rep, ".csv"), CSV_COLUMNS, [(*row, *ident) for row in rows])
    if run.config.eval_trials > 0:
        ev = [(*row, *ident) for row in evaluations or ()]
        write_csv(run.eval_path(rep), EVAL_CSV_COLUMNS, ev)
    write_json(run.path(rep, ".json"), record)
    run.path(rep, ".failed.json").unlink(missing_ok=True)


def write_failure(run: Run, rep: int, error: str, details: str = "") -> None:
    """Record why repetition ``rep`` failed (``details``: e.g. the worker's traceback)."""
    record = {"fingerprint": run.fingerprint, "rep": rep, "error": error, "details": details}
    write_json(run.path(rep, ".failed.json"), record)


def write_summary(run: Run) -> dict[str, Any]:
    """Aggregate the run's finished repetitions r < ``reps`` into ``aggregate.csv`` and
    ``summary.json`` (which lists the ``repetitions`` aggregated and the
    ``failed_repetitions``); return the summary as the file holds it (``None`` where a
    value is undefined)."""
    config = run.config
    spec = load_spec(config.task)
    options = resolve_variant(spec, config.variant).env_options
    period = options.get("control_period", spec.control_period)
    summary: dict[str, Any] = {
        "task": config.task,
        "variant": config.variant,
        "agent": config.agent,
        "params": config.params,
        "seed": config.seed,
        "control_period_s": period,
        "fingerprint": run.fingerprint,
    }
    done = run.finished_reps()
    if done:
        reps = read_repetitions(run.out, done, config.trials)
        ident = identity(config, "")
        rows = [(*row, *ident) for row in aggregate(reps, period)]
        write_csv(run.out / "aggregate.csv", AGGREGATE_COLUMNS + IDENTITY_COLUMNS, rows)
        summary |= learning_summary(reps, period) | normalised_summary(reps, config)
        summary |= metrics_summary(reps)
        if config.eval_trials > 0:
            summary |= greedy_summary(read_evaluations(run, done), config)
    summary["repetitions"] = done
    summary["failed_repetitions"] = [{"rep": r, "error": e} for r, e in run.failures().items()]
    summary = strict(summary)  # what the file holds: null, not NaN
    write_json(run.out / "summary.json", summary)
    return summary


def metrics_summary(reps: dict[str, np.ndarray]) -> dict[str, Any]:
    """Run-level figures of the per-trial metrics (THESIS-AC §0.6): the repetitions that
    diverged (M6), the median first trial that reached the top (M3; ``None`` if none did,
    or the task has no success region), and the mean actor updates per trial (M7)."""
    out: dict[str, Any] = {}
    if "diverged" in reps:
        out["diverged_repetitions"] = int(np.sum(reps["diverged"][:, -1] > 0))
    if "reached_top" in reps:
        first = first_trial_with(reps["reached_top"])
        first = first[np.isfinite(first)]
        out["first_top_trial_median"] = float(np.median(first)) if first.size else None
        out["repetitions_reaching_top"] = int(first.size)
    if "actor_updates" in reps:
        out["actor_updates_per_trial"] = float(reps["actor_updates"].mean())
    return out


def read_evaluations(run: Run, reps: list[int]) -> np.ndarray:
    """The greedy evaluation rows of repetitions ``reps``: a NumPy structured array with the
    fields of ``EVAL_ROW_COLUMNS`` and ``rep``."""
    from lrsel.experiment import EVAL_ROW_COLUMNS

    dtype = [(c, "f8") for c in EVAL_ROW_COLUMNS] + [("rep", "i8")]
    rows = []
    for r in reps:
        with open(run.eval_path(r)) as f:
            rows += [
                (*(float(row[c]) if row[c] != "" else np.nan for c in EVAL_ROW_COLUMNS), r)
                for row in csv.DictReader(f)
            ]
    return np.array(rows, dtype=dtype)


def mean_returns(run: Run) -> np.ndarray:
    """Each finished repetition's mean return per trial (an evaluation's score)."""
    out = []
    for rep in run.finished_reps():
        with open(run.path(rep, ".csv")) as f:
            out.append(np.mean([float(row["return"]) for row in csv.DictReader(f)]))
    return np.array(out)
