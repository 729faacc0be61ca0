"""Model-mismatch protocol: how learning and learned policies hold up when the model is wrong.

Two thesis-style comparisons per agent (sections 4-2-5, 6-7-1, 7-2, 8-2):

* **transfer** — learn on the nominal model; evaluate each repetition's learned agent
  greedily (no exploration, no learning) on every variant for ``eval_trials`` trials; report
  the return per variant (mean over repetitions of each repetition's mean, 95 % t interval)
  and its ratio to the nominal return (returns are negative: a ratio above 1 costs more);
* **relearn** — learn from scratch on each named variant and compare final return and
  learning speed (interaction time to 90 % of the learning) with nominal learning.

Scans (``friction=1x,2x,4x``) add one variant per value (transfer only, unless
``relearn_scans``: relearning costs a full learning run per value), and a plot of return
against the effect's magnitude, one line per agent, with 95 % bands.
"""

from __future__ import annotations

import math
import re
from concurrent.futures import as_completed
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lrsel.agents import agent_class
from lrsel.analysis import mean_ci
from lrsel.errors import UserError
from lrsel.experiment import (
    RunConfig,
    RunObserver,
    run_config_record,
    run_experiment,
    run_repetition,
    worker_pool,
    write_repetition,
    write_summary,
)
from lrsel.records import atomic_write_text, write_csv
from lrsel.spec import load_spec
from lrsel.variants import resolve_variant

TABLE_COLUMNS = (
    "agent", "variant", "effect", "magnitude",
    "transfer_mean", "transfer_ci95_low", "transfer_ci95_high", "transfer_ratio",
    "relearn_final", "relearn_ci95_low", "relearn_ci95_high", "relearn_ratio",
    "relearn_interaction_s_to_90pct",
)  # fmt: skip


@dataclass(frozen=True)
class EvalVariant:
    """A variant to evaluate on; scanned ones carry their effect and numeric magnitude."""

    name: str
    effect: str = ""
    magnitude: float = math.nan


@dataclass
class MismatchPlan:
    task: str
    agents: list[str]
    reps: int = 10
    trials: int = 100
    variants: list[EvalVariant] = field(default_factory=list)
    eval_trials: int = 4
    relearn: bool = True
    relearn_scans: bool = False
    relearn_only: list[str] | None = None  # relearn on these variants only (None: all named)
    seed: int = 0
    workers: int | None = None
    overrides: dict[str, str] = field(default_factory=dict)


def magnitude(text: str) -> float:
    """The number in an effect value (``"2x"`` → 2, ``"1deg"`` → 1, ``"true"`` → 1)."""
    if text.lower() in ("true", "false"):
        return float(text.lower() == "true")
    match = re.match(r"^\s*([-+0-9.eE]+)", text)
    if not match:
        raise UserError(f"cannot read a magnitude from {text!r}")
    return float(match.group(1))


def parse_scan(text: str) -> list[EvalVariant]:
    """``"friction=1x,2x,4x"`` → one ``EvalVariant`` per value."""
    effect, sep, values = text.partition("=")
    if not sep or not values:
        raise UserError(f"--scan expects EFFECT=v1,v2,..., got {text!r}")
    return [
        EvalVariant(f"{effect.strip()}={v.strip()}", effect.strip(), magnitude(v))
        for v in values.split(",")
    ]


class _SaveAgentAtEnd(RunObserver):
    def __init__(self, path: Path, last_trial: int) -> None:
        self.path, self.last_trial = path, last_trial

    def end_trial(self, record, env, agent) -> None:
        if record.trial == self.last_trial:
            agent.save(self.path)


def _train(config: RunConfig, rep: int, agent_path: Path) -> tuple[int, list, dict]:
    record = run_config_record(config, rep)
    rows = run_repetition(config, rep, observer=_SaveAgentAtEnd(agent_path, config.trials - 1))
    return rep, rows, record


def _evaluate(config: RunConfig, rep: int, agent_path: Path) -> tuple[int, str, float]:
    """Mean greedy return of a trained agent over ``config.trials`` trials."""
    agent = agent_class(config.agent).load(agent_path)
    agent.greedy = True
    rows = run_repetition(config, rep, agent=agent)
    return rep, config.variant, float(np.mean([r[1] for r in rows]))


def _progress(futures, desc: str, quiet: bool):
    if quiet:
        return as_completed(futures)
    from tqdm import tqdm

    return tqdm(as_completed(futures), total=len(futures), desc=desc, unit="job", leave=False)


def run_mismatch(plan: MismatchPlan, out: Path, quiet: bool = False) -> list[dict]:
    """Run the protocol and write ``mismatch.csv``, ``mismatch.md`` and scan plots."""
    spec = load_spec(plan.task)
    variants = [EvalVariant("nominal")] + [v for v in plan.variants if v.name != "nominal"]
    for v in variants:
        resolve_variant(spec, v.name)  # validate everything before any work
    rows = []
    for agent in plan.agents:
        params = agent_class(agent).resolve_params(spec, plan.overrides)
        train_dir = out / agent / "train"
        train_dir.mkdir(parents=True, exist_ok=True)
        config = RunConfig(plan.task, agent, params, "nominal", plan.trials, plan.reps, plan.seed)
        paths = [train_dir / f"rep-{r:03d}.agent" for r in range(plan.reps)]
        with worker_pool(plan.workers, plan.reps) as pool:
            futures = [pool.submit(_train, config, r, paths[r]) for r in range(plan.reps)]
            for f in _progress(futures, f"{agent}: learn nominal", quiet):
                rep, trial_rows, record = f.result()
                write_repetition(train_dir, config, rep, trial_rows, record)
        nominal_summary = write_summary(train_dir, config)

        transfer: dict[str, np.ndarray] = {v.name: np.empty(plan.reps) for v in variants}
        with worker_pool(plan.workers, plan.reps * len(variants)) as pool:
            futures = []
            for i, v in enumerate(variants):
                for r in range(plan.reps):
                    seed = int(np.random.SeedSequence([plan.seed, i, r]).generate_state(1)[0])
                    ev = RunConfig(
                        plan.task, agent, params, v.name, plan.eval_trials, plan.reps, seed
                    )
                    futures.append(pool.submit(_evaluate, ev, r, paths[r]))
            for f in _progress(futures, f"{agent}: transfer", quiet):
                rep, name, value = f.result()
                transfer[name][rep] = value
        nominal_transfer = transfer["nominal"].mean()

        for v in variants:
            mean, lo, hi = (x.item() for x in mean_ci(transfer[v.name][:, None]))
            row = {
                "agent": agent, "variant": v.name, "effect": v.effect, "magnitude": v.magnitude,
                "transfer_mean": mean, "transfer_ci95_low": lo, "transfer_ci95_high": hi,
                "transfer_ratio": mean / nominal_transfer,
            }  # fmt: skip
            chosen = plan.relearn_only is None or v.name in plan.relearn_only or v.name == "nominal"
            if plan.relearn and chosen and (plan.relearn_scans or not v.effect):
                summary = nominal_summary
                if v.name != "nominal":
                    relearn_dir = out / agent / "relearn" / _slug(v.name)
                    relearn_dir.mkdir(parents=True, exist_ok=True)
                    cfg = RunConfig(
                        plan.task, agent, params, v.name, plan.trials, plan.reps, plan.seed
                    )
                    summary = run_experiment(cfg, relearn_dir, plan.workers, progress=not quiet)
                lo, hi = summary["final_return_ci95"]
                row |= {
                    "relearn_final": summary["final_return"], "relearn_ci95_low": lo,
                    "relearn_ci95_high": hi,
                    "relearn_ratio": summary["final_return"] / nominal_summary["final_return"],
                    "relearn_interaction_s_to_90pct": summary["interaction_s_to_90pct"],
                }  # fmt: skip
            rows.append(row)
    write_tables(rows, out, plan)
    plot_scans(rows, out, plan.task)
    return rows


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.+-]+", "_", name)


def write_tables(rows: list[dict], out: Path, plan: MismatchPlan) -> None:
    write_csv(
        out / "mismatch.csv", TABLE_COLUMNS, [[r.get(c, "") for c in TABLE_COLUMNS] for r in rows]
    )
    lines = [
        f"# Model mismatch on {plan.task}",
        "",
        f"{plan.reps} repetitions of {plan.trials} learning trials on the nominal model; each "
        f"learned agent evaluated greedily for {plan.eval_trials} trials per variant.",
        "Ratios are return / nominal return (returns are negative: above 1 is worse).",
        "",
        "| agent | variant | transfer return (95 % CI) | ratio | relearned final return (95 % CI) "
        "| ratio | relearn: 90 % after |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        relearn = (
            f"{r['relearn_final']:.0f} ({r['relearn_ci95_low']:.0f} .. "
            f"{r['relearn_ci95_high']:.0f}) | {r['relearn_ratio']:.2f} | "
            f"{r['relearn_interaction_s_to_90pct']:.0f} s"
            if "relearn_final" in r
            else "— | — | —"
        )
        lines.append(
            f"| {r['agent']} | `{r['variant']}` | {r['transfer_mean']:.0f} "
            f"({r['transfer_ci95_low']:.0f} .. {r['transfer_ci95_high']:.0f}) | "
            f"{r['transfer_ratio']:.2f} | {relearn} |"
        )
    atomic_write_text(out / "mismatch.md", "\n".join(lines) + "\n")


def plot_scans(rows: list[dict], out: Path, task: str | None = None) -> list[Path]:
    """One figure per scanned effect: return against magnitude (in the effect's unit,
    ``lrsel.plotting.effect_axis``), one line per agent."""
    effects = sorted({r["effect"] for r in rows if r["effect"]})
    if not effects:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lrsel.plotting import RETURN_LABEL, effect_axis, readable_ticks

    spec = load_spec(task) if task else None

    written = []
    for effect in effects:
        keys = [("transfer", "transfer (greedy, learned on nominal)")]
        if any("relearn_final" in r for r in rows if r["effect"] == effect):
            keys.append(("relearn", "relearned on the variant (final return)"))
        fig, axes = plt.subplots(1, len(keys), figsize=(5.5 * len(keys), 4), squeeze=False)
        scanned = [r for r in rows if r["effect"] == effect]
        xlabel, x_scale = effect_axis(
            effect,
            [r["variant"].partition("=")[2] for r in scanned],
            [r["magnitude"] for r in scanned],
            spec,
        )
        for ax, (key, title) in zip(axes[0], keys, strict=True):
            for agent in sorted({r["agent"] for r in rows}):
                pts = sorted(
                    (r for r in rows if r["agent"] == agent and r["effect"] == effect),
                    key=lambda r: r["magnitude"],
                )
                mean_key = "transfer_mean" if key == "transfer" else "relearn_final"
                x = [r["magnitude"] * x_scale for r in pts]
                y = [r[mean_key] for r in pts]
                lo = [r[f"{key}_ci95_low"] for r in pts]
                hi = [r[f"{key}_ci95_high"] for r in pts]
                (line,) = ax.plot(x, y, "o-", label=agent)
                if np.isfinite(lo).all():
                    ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.25, lw=0)
            ax.set_xlabel(xlabel)
            ax.set_ylabel(RETURN_LABEL)
            readable_ticks(ax)
            ax.set_title(title, fontsize=10)
            ax.grid(alpha=0.3)
            ax.legend()
        fig.tight_layout()
        path = out / f"scan_{_slug(effect)}.png"
        tmp = path.with_name(f".{path.stem}.tmp.png")
        fig.savefig(tmp, dpi=110)
        plt.close(fig)
        tmp.replace(path)
        written.append(path)
    return written
