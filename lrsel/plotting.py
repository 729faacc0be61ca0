"""Learning curves with confidence bands (matplotlib, headless)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lrsel.analysis import mean_ci, read_repetitions
from lrsel.errors import UserError


def _run_label(run_dir: Path) -> tuple[str, float]:
    summary = run_dir / "summary.json"
    if summary.is_file():
        s = json.loads(summary.read_text())
        label = f"{s['agent']} ({s['variant']})" if s["variant"] != "nominal" else s["agent"]
        return label, float(s["control_period_s"])
    config = json.loads(next(run_dir.glob("rep-*.json")).read_text())
    return config["agent"]["name"], float(config["task"]["control_period"])


def _reference(run_dir: Path) -> dict | None:
    from lrsel.reference.compute import cached_reference

    summary = json.loads((run_dir / "summary.json").read_text())
    return cached_reference(summary["task"], summary["variant"])


def plot_runs(
    run_dirs: Sequence[Path],
    out: Path,
    labels: Sequence[str] | None = None,
    title: str = "",
    normalised: bool = False,
) -> Path:
    """Mean return per trial with its 95 % confidence band for each run, one figure.

    The lower x axis counts trials; the upper one shows the interaction time (min) of the
    first run. With a cached optimal-control reference (``lrsel reference``) the optimum and
    the zero policy are drawn as reference lines; ``normalised`` plots the score
    (R − R_zero)/(R_opt − R_zero) instead of the return (it needs the reference).
    """
    import matplotlib

    from lrsel.experiment import normalised_returns

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2))
    first_time = None
    for i, run_dir in enumerate(map(Path, run_dirs)):
        reps = read_repetitions(run_dir)
        label, period = _run_label(run_dir)
        if labels:
            label = labels[i]
        trials = reps["trial"][0] + 1
        values = reps["return"]
        ref = _reference(run_dir) if (run_dir / "summary.json").is_file() else None
        if normalised:
            if ref is None:
                raise UserError(
                    f"{run_dir}: no reference cached for its task and variant; "
                    "run 'lrsel reference TASK --variant V' first"
                )
            values = normalised_returns(values, ref)
        if ref is not None and i == 0:
            lines = (1.0, 0.0) if normalised else (ref["optimum_return"], ref["zero_return"])
            ax.axhline(lines[0], color="k", ls="--", lw=1, label="optimum (reference)")
            ax.axhline(lines[1], color="0.5", ls=":", lw=1, label="zero action")
        mean, lo, hi = mean_ci(values)
        (line,) = ax.plot(trials, mean, label=f"{label} (n={reps['return'].shape[0]})")
        if np.isfinite(lo).all():
            ax.fill_between(trials, lo, hi, color=line.get_color(), alpha=0.25, lw=0)
        if first_time is None:
            minutes = np.cumsum(reps["steps"].mean(axis=0)) * period / 60.0
            first_time = (trials, minutes)
    ax.set_xlabel("trial")
    ax.set_ylabel("normalised score" if normalised else "return per trial")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    if title:
        ax.set_title(title)
    if first_time is not None and len(first_time[0]) > 1:
        t, m = first_time
        top = ax.secondary_xaxis(
            "top",
            functions=(lambda x: np.interp(x, t, m), lambda y: np.interp(y, m, t)),
        )
        top.set_xlabel("interaction time (min)")
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp{out.suffix}")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(out)
    return out
