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

Every learning and evaluation repetition is one job of one ``lrsel.jobs`` runner, all in one
pool; each configuration has its own folder (``AGENT/train``, ``AGENT/transfer/VARIANT``,
``AGENT/relearn/VARIANT``, see ``lrsel.runs``) and the protocol's own ``run.json`` records
the plan, so running the same command again continues an interrupted protocol.
"""

from __future__ import annotations

import math
import re
import zlib
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from lrsel.agents import agent_class
from lrsel.analysis import mean_ci
from lrsel.errors import UserError
from lrsel.experiment import RunConfig
from lrsel.jobs import Job, JobRunner
from lrsel.records import atomic_write_text, write_csv
from lrsel.runs import Run, check_folder, claim_folder, digest, mean_returns, write_summary
from lrsel.spec import load_spec
from lrsel.variants import resolve_variant

TABLE_COLUMNS = (
    "agent", "variant", "effect", "magnitude",
    "transfer_mean", "transfer_ci95_low", "transfer_ci95_high", "transfer_ratio",
    "relearn_final", "relearn_ci95_low", "relearn_ci95_high", "relearn_ratio",
    "relearn_interaction_s_to_90pct",
    "task", "rep", "seed",
)  # fmt: skip
"""``mismatch.csv``: one row per agent and variant; with ``agent`` and ``variant`` the last
three complete the identity columns of every lrsel CSV (``rep`` empty: over repetitions)."""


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


def evaluation_seed(seed: int, variant: str) -> int:
    """The seed of the greedy evaluations on ``variant``: derived from the run seed and the
    variant's name, so it does not depend on which other variants are evaluated."""
    seq = np.random.SeedSequence([seed, zlib.crc32(variant.encode())])
    return int(seq.generate_state(1)[0])


@dataclass
class AgentRuns:
    """The runs of one agent: learning on the nominal model, evaluations, relearning."""

    train: Run
    transfer: dict[str, Run]
    relearn: dict[str, Run]


def plan_runs(plan: MismatchPlan, out: Path) -> dict[str, AgentRuns]:
    """Every configuration of the protocol and its folder, per agent."""
    spec = load_spec(plan.task)
    variants = plan_variants(plan)
    runs = {}
    for agent in plan.agents:
        params = agent_class(agent).resolve_params(spec, plan.overrides)
        learn = {
            v.name: RunConfig(plan.task, agent, params, v.name, plan.trials, plan.reps, plan.seed)
            for v in variants
        }
        train = Run(learn["nominal"], out / agent / "train", "learn-save-agent")
        transfer = {}
        for v in variants:
            seed = evaluation_seed(plan.seed, v.name)
            config = replace(learn[v.name], trials=plan.eval_trials, seed=seed)
            transfer[v.name] = Run(
                config, out / agent / "transfer" / _slug(v.name), "evaluate", train
            )
        relearn = {
            v.name: Run(learn[v.name], out / agent / "relearn" / _slug(v.name))
            for v in variants
            if v.name != "nominal" and relearns(plan, v)
        }
        runs[agent] = AgentRuns(train, transfer, relearn)
    return runs


def plan_variants(plan: MismatchPlan) -> list[EvalVariant]:
    """Nominal first, then the plan's variants; ``UserError`` for two with one folder."""
    variants = [EvalVariant("nominal")] + [v for v in plan.variants if v.name != "nominal"]
    slugs: dict[str, str] = {}
    for v in variants:
        other = slugs.setdefault(_slug(v.name), v.name)
        if other != v.name:
            raise UserError(
                f"variants {other!r} and {v.name!r} would share a folder; name one otherwise"
            )
    return variants


def relearns(plan: MismatchPlan, v: EvalVariant) -> bool:
    chosen = plan.relearn_only is None or v.name in plan.relearn_only or v.name == "nominal"
    return plan.relearn and chosen and (plan.relearn_scans or not v.effect)


def plan_record(plan: MismatchPlan) -> dict:
    """The protocol's configuration (``run.json``): the plan without repetitions and workers."""
    record = asdict(plan)
    for key in ("reps", "workers"):
        record.pop(key)
    record["variants"] = [v.name for v in plan.variants]  # the names define them
    return {"kind": "mismatch", **record}


def run_mismatch(
    plan: MismatchPlan, out: Path, quiet: bool = False
) -> tuple[list[dict], dict[tuple[str, int], str]]:
    """Run (or continue) the protocol and write ``mismatch.csv``, ``mismatch.md`` and scan
    plots; return the table rows and the failed repetitions (folder, rep → reason). Raises
    ``lrsel.jobs.RunStopped`` when interrupted (finished repetitions are kept)."""
    spec = load_spec(plan.task)
    variants = plan_variants(plan)
    for v in variants:
        resolve_variant(spec, v.name)  # validate everything before any work
    runs = plan_runs(plan, out)
    jobs = []
    for agent_runs in runs.values():
        for run in (agent_runs.train, *agent_runs.relearn.values(), *agent_runs.transfer.values()):
            jobs += [Job(run, r) for r in range(plan.reps)]
    record = plan_record(plan)
    check_folder(out, digest(record), record)
    JobRunner.check(jobs)
    claim_folder(out, digest(record), record)
    outcome = JobRunner(plan.workers, not quiet, desc="mismatch").run(jobs)

    rows = []
    for agent, agent_runs in runs.items():
        nominal_summary = write_summary(agent_runs.train)
        transfer = {name: mean_returns(run) for name, run in agent_runs.transfer.items()}
        nominal_transfer = _mean(transfer["nominal"])
        for v in variants:
            mean, lo, hi = _mean_ci(transfer[v.name])
            row = {
                "agent": agent, "variant": v.name, "effect": v.effect, "magnitude": v.magnitude,
                "transfer_mean": mean, "transfer_ci95_low": lo, "transfer_ci95_high": hi,
                "transfer_ratio": mean / nominal_transfer,
                "task": spec.name, "rep": "", "seed": plan.seed,
            }  # fmt: skip
            if v.name == "nominal" and relearns(plan, v):
                summary = nominal_summary
            elif v.name in agent_runs.relearn:
                summary = write_summary(agent_runs.relearn[v.name])
            else:
                summary = None
            if summary is not None:
                final = summary.get("final_return", math.nan)
                lo, hi = (
                    math.nan if v is None else v
                    for v in summary.get("final_return_ci95", (None, None))
                )
                row |= {
                    "relearn_final": final, "relearn_ci95_low": lo, "relearn_ci95_high": hi,
                    "relearn_ratio": final / nominal_summary.get("final_return", math.nan),
                    "relearn_interaction_s_to_90pct":
                        summary.get("interaction_s_to_90pct", math.nan),
                }  # fmt: skip
            rows.append(row)
    write_tables(rows, out, plan)
    plot_scans(rows, out, plan.task)
    return rows, outcome.failures


def _mean(x: np.ndarray) -> float:
    return float(x.mean()) if len(x) else math.nan


def _mean_ci(x: np.ndarray) -> tuple[float, float, float]:
    """Mean of the repetitions' values and its 95 % interval (NaN without values)."""
    if not len(x):
        return math.nan, math.nan, math.nan
    mean, lo, hi = mean_ci(x[:, None])
    return mean.item(), lo.item(), hi.item()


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
