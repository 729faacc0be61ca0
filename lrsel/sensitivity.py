"""Sensitivity of sweeps: score against each swept parameter, and each agent's tuning effort.

``sensitivity_report(sweep_dirs, out)`` reads the ``sweep.json`` and ``sweep.csv`` that
``lrsel sweep`` wrote and writes ``out/sensitivity.md``, ``sensitivity.json`` and
``sensitivity.png`` (one panel per swept parameter: the score at each value with its 95 %
confidence band, log axes where the grid is logarithmic).

The *score* of a point is its final normalised score (R − R_zero)/(R_opt − R_zero) (0 the
zero action, 1 the optimal-control reference; mean over repetitions of the last 10 % of
trials) when every point has one, else its final return. A *study* is one agent at one
variant in one sweep. Its tuning effort is summarised by

* ``share_within_90pct``: the share of the study's points whose score is within 90 % of its
  best, score ≥ best − 0.1·|best| (for a positive normalised best: ≥ 0.9·best); a large
  share means most settings tried work about as well as the best one;
* per parameter (one axis of the design), the *one-at-a-time loss* around the anchor point
  (the best point of a factorial design; the base point of a one-at-a-time design, whose
  axes pass only through it): along the line through the anchor on which only that
  parameter changes, ``loss_step`` is the largest drop from the anchor to a neighbouring
  value on the line, and ``loss_range`` the drop to the worst value on it.

No peer suite reports such a figure; it condenses what the thesis judged by eye from its
one-at-a-time figures (4-5, 7-2, 7-3; section 8-1).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lrsel.errors import UserError
from lrsel.records import check_writable, write_json

__all__ = ["Study", "load_studies", "most_sensitive", "sensitivity_report", "tuning_effort"]


@dataclass
class Line:
    """One parameter's values along the line through the anchor, sorted by ``x``."""

    key: str
    label: str
    x: list[float]
    ticks: list[str] | None  # categorical axis labels (None: numeric axis)
    score: list[float]
    low: list[float]
    high: list[float]
    log: bool
    anchor: int  # index of the anchor point on the line
    loss_step: float
    loss_range: float


@dataclass
class Study:
    """The points of one agent at one variant in one sweep."""

    name: str
    agent: str
    variant: str
    sweep: Path
    design: str
    score_name: str
    values: list[dict[str, str]]
    score: np.ndarray
    low: np.ndarray
    high: np.ndarray
    reps: list[int]
    trials: int
    axes: list[dict[str, Any]]
    lines: list[Line] = field(default_factory=list)

    @property
    def best(self) -> int:
        return int(np.nanargmax(self.score))


def _float(text: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def load_studies(sweep_dir: Path) -> list[Study]:
    """The studies of one sweep folder; ``UserError`` if it is not one."""
    import csv

    sweep_dir = Path(sweep_dir)
    try:
        record = json.loads((sweep_dir / "sweep.json").read_text())
        with open(sweep_dir / "sweep.csv", newline="") as f:
            rows = list(csv.DictReader(f))
    except FileNotFoundError:
        raise UserError(
            f"{sweep_dir} is not a sweep folder (no sweep.json and sweep.csv)"
        ) from None
    except (OSError, ValueError) as exc:
        raise UserError(f"{sweep_dir}: damaged sweep files ({exc})") from None
    keys = record["keys"]
    normalised = bool(rows) and all(r["final_normalised_score"] != "" for r in rows)
    col = "final_normalised" if normalised else "final_return"
    studies = []
    groups: dict[tuple[str, str], list[dict]] = {}
    for row in rows:
        if row["reps"] in ("", "0") or row["final_return"] == "":
            continue  # a point without a finished repetition has no score
        groups.setdefault((row["agent"], row["variant"]), []).append(row)
    for (agent, variant), members in groups.items():
        name = agent if variant == "nominal" else f"{agent}@{variant}"
        score = np.array(
            [_float(r["final_normalised_score" if normalised else "final_return"]) for r in members]
        )
        studies.append(
            Study(
                name=name,
                agent=agent,
                variant=variant,
                sweep=sweep_dir,
                design=record["design"],
                score_name="normalised score" if normalised else "final return",
                values=[{k: r[k] for k in keys} for r in members],
                score=score,
                low=np.array([_float(r[f"{col}_ci95_low"]) for r in members]),
                high=np.array([_float(r[f"{col}_ci95_high"]) for r in members]),
                reps=[int(r["reps"]) for r in members],
                trials=int(members[0]["trials"]),
                axes=record["axes"].get(agent, []),
            )
        )
    if not studies:
        raise UserError(f"{sweep_dir}: no point has a finished repetition yet")
    return studies


def _numbers(text: str) -> list[float] | None:
    parts = [p for p in text.split(",")]
    nums = [_float(p) for p in parts]
    return None if any(math.isnan(n) for n in nums) else nums


def _positions(key: str, texts: list[str]) -> tuple[list[float], list[str] | None, str]:
    """x positions of values (numbers, the one varying entry of vectors, else categories)
    and the axis label."""
    nums = [_numbers(t) for t in texts]
    if all(n is not None for n in nums):
        if all(len(n) == 1 for n in nums):
            return [n[0] for n in nums], None, key
        if len({len(n) for n in nums}) == 1:
            varying = [i for i in range(len(nums[0])) if len({n[i] for n in nums}) > 1]
            if len(varying) == 1:
                i = varying[0]
                return [n[i] for n in nums], None, f"{key}[{i}]"
    order = list(dict.fromkeys(texts))
    return [float(order.index(t)) for t in texts], order, key


def _line(study: Study, axis: dict, anchor: int) -> Line | None:
    """The anchor's line along ``axis`` (points equal to the anchor in every other key)."""
    keys = axis["keys"]
    other = [k for k in study.values[anchor] if k not in keys]
    members = [
        i for i, v in enumerate(study.values) if all(v[k] == study.values[anchor][k] for k in other)
    ]
    if len(members) < 2 or axis["kind"] == "random" and len(keys) > 1:
        return None
    key = keys[0]
    label_key = key if len(keys) == 1 else "+".join(keys)
    x, ticks, label = _positions(key, [study.values[i][key] for i in members])
    if ticks is not None and len(keys) > 1:
        label = label_key
    order = np.argsort(x, kind="stable")
    members = [members[i] for i in order]
    x = [x[i] for i in order]
    if ticks is not None:
        ticks = [study.values[i][key] for i in members]
        x = list(range(len(members)))
    pos = members.index(anchor)
    s = study.score[members]
    a = study.score[anchor]
    neighbours = [j for j in (pos - 1, pos + 1) if 0 <= j < len(members)]
    return Line(
        key=label_key,
        label=label,
        x=[float(v) for v in x],
        ticks=ticks,
        score=s.tolist(),
        low=study.low[members].tolist(),
        high=study.high[members].tolist(),
        log=bool(axis.get("log")) and ticks is None and min(x) > 0,
        anchor=pos,
        loss_step=float(max(a - s[j] for j in neighbours)),
        loss_range=float(a - np.nanmin(s)),
    )


def _value(line: Line, i: int) -> str:
    return line.ticks[i] if line.ticks is not None else f"{line.x[i]:g}"


def anchor_of(study: Study) -> int:
    """The best point (factorial design) or the base point (one-at-a-time: the first)."""
    return 0 if study.design == "one-at-a-time" else study.best


def tuning_effort(study: Study) -> dict[str, Any]:
    """The study's tuning-effort figures (see the module docstring); fills ``study.lines``."""
    best = study.best
    b = float(study.score[best])
    threshold = b - 0.1 * abs(b)
    share = float(np.mean(study.score >= threshold))
    anchor = anchor_of(study)
    study.lines = [ln for axis in study.axes if (ln := _line(study, axis, anchor)) is not None]
    return {
        "study": study.name,
        "agent": study.agent,
        "variant": study.variant,
        "sweep": str(study.sweep),
        "design": study.design,
        "score": study.score_name,
        "points": len(study.score),
        "reps": sorted(set(study.reps)),
        "trials": study.trials,
        "best": {"values": study.values[best], "score": b},
        "anchor": {"values": study.values[anchor], "score": float(study.score[anchor])},
        "within_90pct_threshold": threshold,
        "share_within_90pct": share,
        "one_at_a_time": {
            ln.key: {
                "loss_step": ln.loss_step,
                "loss_range": ln.loss_range,
                "worst_value": _value(ln, int(np.nanargmin(ln.score))),
                "best_value": _value(ln, int(np.nanargmax(ln.score))),
            }
            for ln in study.lines
        },
    }


def most_sensitive(effort: dict[str, Any]) -> str | None:
    """The parameter of a ``tuning_effort`` record whose one-at-a-time loss range is the
    largest (``None`` without one-at-a-time lines)."""
    oat = effort["one_at_a_time"]
    return max(oat, key=lambda k: oat[k]["loss_range"]) if oat else None


def _plot(studies: list[Study], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lrsel.plotting import readable_ticks

    keys = list(dict.fromkeys(ln.key for s in studies for ln in s.lines))
    if not keys:
        return
    cols = min(3, len(keys))
    rows = math.ceil(len(keys) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows), squeeze=False)
    for ax, key in zip(axes.flat, keys, strict=False):
        for n, study in enumerate(studies):
            line = next((ln for ln in study.lines if ln.key == key), None)
            if line is None:
                continue
            color = f"C{n}"
            ax.plot(line.x, line.score, "o-", color=color, label=study.name, ms=4)
            lo, hi = np.array(line.low), np.array(line.high)
            if np.isfinite(lo).all() and np.isfinite(hi).all():
                ax.fill_between(line.x, lo, hi, color=color, alpha=0.2, lw=0)
            ax.plot([line.x[line.anchor]], [line.score[line.anchor]], "*", color=color, ms=11)
            best = float(np.nanmax(study.score))
            ax.axhline(best - 0.1 * abs(best), color=color, ls=":", lw=1)
            if line.log:
                ax.set_xscale("log")
            if line.ticks is not None:
                ax.set_xticks(line.x, line.ticks, rotation=20, fontsize=7)
            ax.set_xlabel(line.label)
        ax.set_ylabel(studies[0].score_name)
        readable_ticks(ax)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(keys) :]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    fig.suptitle("score against each parameter (band: 95 % CI; ★ anchor; dotted: 90 % of best)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fmt(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{x:.3g}" if abs(x) < 10 else f"{x:.0f}"


def _markdown(studies: list[Study], efforts: list[dict]) -> str:
    lines = [
        "# Sensitivity and tuning effort",
        "",
        "Share within 90 %: the share of the swept points whose score is at least "
        "best − 0.1·|best|. One-at-a-time loss: the score lost when one parameter alone moves "
        "from the anchor to a neighbouring value (step) or to its worst value (range).",
        "",
        "| study | design | points × reps × trials | best score (at) | share within 90 % |"
        " largest one-at-a-time loss (step / range) |",
        "|---|---|---|---|---|---|",
    ]
    ranked = sorted(efforts, key=lambda e: -e["share_within_90pct"])
    for e in ranked:
        at = ", ".join(f"{k}={v}" for k, v in e["best"]["values"].items())
        oat, worst = e["one_at_a_time"], most_sensitive(e)
        loss = (
            f"{worst}: {_fmt(oat[worst]['loss_step'])} / {_fmt(oat[worst]['loss_range'])}"
            if worst
            else "–"
        )
        reps = "/".join(str(r) for r in e["reps"])
        lines.append(
            f"| {e['study']} | {e['design']} | {e['points']} × {reps} × {e['trials']} | "
            f"{_fmt(e['best']['score'])} ({at}) | {100 * e['share_within_90pct']:.0f} % | {loss} |"
        )
    for study, e in zip(studies, efforts, strict=True):
        anchor = ", ".join(f"{k}={v}" for k, v in e["anchor"]["values"].items())
        kind = "base" if study.design == "one-at-a-time" else "best"
        lines += [
            "",
            f"## {study.name}",
            "",
            f"Score: {study.score_name}; anchor ({kind} point): {anchor}, "
            f"score {_fmt(e['anchor']['score'])}.",
            "",
            "| parameter | value: score (95 % CI) | loss step | loss range |",
            "|---|---|---|---|",
        ]
        for ln in study.lines:
            vals = ln.ticks or [f"{v:g}" for v in ln.x]
            cells = "; ".join(
                f"{'**' if i == ln.anchor else ''}{v}{'**' if i == ln.anchor else ''}: "
                f"{_fmt(s)} ({_fmt(lo)} .. {_fmt(hi)})"
                for i, (v, s, lo, hi) in enumerate(
                    zip(vals, ln.score, ln.low, ln.high, strict=True)
                )
            )
            lines.append(f"| {ln.label} | {cells} | {_fmt(ln.loss_step)} | {_fmt(ln.loss_range)} |")
    return "\n".join(lines) + "\n"


def sensitivity_report(sweep_dirs: list[Path], out: Path) -> Path:
    """Write ``out/sensitivity.md``, ``.json`` and ``.png`` for the sweeps; return the
    Markdown file's path."""
    studies = [s for d in sweep_dirs for s in load_studies(Path(d))]
    names = [s.name for s in studies]
    for s in studies:  # the same agent in two sweeps: name the sweep too
        if names.count(s.name) > 1:
            s.name = f"{s.name} ({s.sweep.name})"
    names = [s.score_name for s in studies]
    if len(set(names)) > 1:  # compare like with like
        raise UserError("some sweeps have normalised scores and others not; report them apart")
    out = Path(out)
    check_writable(out)
    out.mkdir(parents=True, exist_ok=True)
    efforts = [tuning_effort(s) for s in studies]
    _plot(studies, out / "sensitivity.png")
    write_json(out / "sensitivity.json", {"studies": efforts})
    from lrsel.records import atomic_write_text

    path = out / "sensitivity.md"
    atomic_write_text(path, _markdown(studies, efforts))
    return path
