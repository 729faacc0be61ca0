"""Learning curves with confidence bands (matplotlib, headless)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lrsel.analysis import mean_ci, read_repetitions
from lrsel.errors import UserError
from lrsel.records import check_writable


def _summary(run_dir: Path) -> dict | None:
    """The run's ``summary.json`` (None if it has none); ``UserError`` if it is damaged."""
    path = run_dir / "summary.json"
    if not path.is_file():
        return None
    try:
        summary = json.loads(path.read_text())
        missing = [k for k in ("task", "variant", "agent", "control_period_s") if k not in summary]
    except (OSError, ValueError, TypeError) as exc:
        raise UserError(f"{path} is damaged ({type(exc).__name__}: {exc})") from None
    if missing:
        raise UserError(f"{path} is damaged (no {', '.join(missing)})")
    return summary


def _run_label(run_dir: Path, summary: dict | None) -> tuple[str, float]:
    if summary is not None:
        s = summary
        label = f"{s['agent']} ({s['variant']})" if s["variant"] != "nominal" else s["agent"]
        return label, float(s["control_period_s"])
    path = next(run_dir.glob("rep-*.json"), None)
    try:
        config = json.loads(path.read_text())
        return config["agent"]["name"], float(config["task"]["control_period"])
    except (AttributeError, OSError, ValueError, KeyError, TypeError) as exc:
        raise UserError(f"{run_dir}: no readable summary.json or rep-*.json ({exc})") from None


def _repetitions(run_dir: Path, summary: dict | None) -> dict[str, np.ndarray]:
    """The repetitions the run's summary aggregated (all ``rep-*.csv`` without one)."""
    reps = None if summary is None else summary.get("repetitions")
    if reps is not None and not (isinstance(reps, list) and all(type(r) is int for r in reps)):
        raise UserError(f"{run_dir / 'summary.json'} is damaged (repetitions: {reps!r})")
    if reps == []:
        raise UserError(f"{run_dir} has no finished repetition (see its summary.json)")
    return read_repetitions(run_dir, reps, None if summary is None else summary.get("trials"))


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
    out = Path(out)
    check_writable(out.parent)
    import matplotlib

    from lrsel.experiment import normalised_returns
    from lrsel.reference.compute import cached_reference

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2))
    first_time = None
    for i, run_dir in enumerate(map(Path, run_dirs)):
        summary = _summary(run_dir)
        reps = _repetitions(run_dir, summary)
        label, period = _run_label(run_dir, summary)
        if labels:
            label = labels[i]
        trials = reps["trial"][0] + 1
        values = reps["return"]
        ref = None if summary is None else cached_reference(summary["task"], summary["variant"])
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
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp{out.suffix}")
    try:
        fig.savefig(tmp, dpi=120)
        tmp.replace(out)
    except (OSError, ValueError) as exc:
        tmp.unlink(missing_ok=True)
        raise UserError(f"cannot write the figure {out}: {exc}") from None
    finally:
        plt.close(fig)
    return out
