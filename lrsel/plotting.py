"""Learning curves with confidence bands (matplotlib, headless)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from lrsel.analysis import mean_ci, read_repetitions
from lrsel.errors import UserError
from lrsel.records import check_writable

RETURN_LABEL = "return per trial (sum of rewards)"
SCORE_LABEL = "normalised score (0 zero action, 1 optimum)"

# Axis quantity and unit of each effect's scanned value (a plain number; "Nx" values are
# scales of the nominal value, "Ndeg" angles in degrees). "{state}"/"{unit}": the task's
# first state component, which the magnitude of a per-component noise scan is.
EFFECT_AXES = {
    "ideal": ("rigid core only", "0 off, 1 on"),
    "backlash": ("backlash half-width δ", "rad"),
    "friction": ("added Coulomb friction", "N m"),
    "damping": ("added viscous damping", "N m s"),
    "rotor_inertia": ("added rotor inertia", "kg m²"),
    "mass": ("pendulum mass", "× nominal"),
    "length": ("pendulum length", "× nominal"),
    "mass1": ("link 1 mass", "× nominal"),
    "mass2": ("link 2 mass", "× nominal"),
    "length1": ("link 1 length", "× nominal"),
    "length2": ("link 2 length", "× nominal"),
    "motor_K": ("motor constant K", "× nominal"),
    "motor_R": ("motor resistance R", "× nominal"),
    "gain": ("actuator gain", "× nominal"),
    "control_period": ("control period", "s"),
    "delay": ("action delay", "control steps"),
    "noise": ("sensor noise σ of {state}", "{unit}"),
    "quantisation": ("encoder resolution", "rad"),
    "faults": ("faulty readings", "probability per sample"),
    "fault_offset": ("faulty reading's jump", "rad"),
    "fault_length": ("faulty reading's length", "samples"),
    "fd_velocity": ("finite-difference velocity", "0 off, 1 on"),
    "reward_from": ("reward from", "0 true, 1 observed"),
}
_PREFIXES = ((1.0, ""), (1e-3, "m"), (1e-6, "µ"), (1e-9, "n"))  # largest first
_SI_UNITS = {"N m", "N m s", "kg m²", "rad", "s"}


def readable_ticks(ax, nbins: int = 6) -> None:
    """At most ``nbins`` + 1 ticks on each axis at round steps, so labels do not collide."""
    from matplotlib.ticker import MaxNLocator

    for axis in (ax.xaxis, ax.yaxis):
        if axis.get_scale() == "linear":
            axis.set_major_locator(MaxNLocator(nbins=nbins, steps=[1, 2, 2.5, 5, 10]))


def effect_axis(
    effect: str, values: Sequence[str], magnitudes: Sequence[float], spec=None
) -> tuple[str, float]:
    """The axis label "quantity (unit)" of a scan over ``effect`` with the given value
    strings and their ``magnitudes``, and the factor that turns magnitudes into the label's
    unit: the SI prefix that keeps the largest at 1 or more (0.004 N m → 4 mN m)."""
    quantity, unit = EFFECT_AXES.get(effect, (effect, ""))
    texts = [str(v).strip() for v in values]
    if texts and all(v.endswith("x") for v in texts):  # "Nx" scales the nominal value
        quantity, unit = quantity.removeprefix("added "), "× nominal"
    if effect == "quantisation" and texts and all(v.endswith("deg") for v in texts):
        unit = "deg"
    if "{" in quantity + unit:
        state, state_unit = (
            (spec.state_names[0], spec.state_units[0]) if spec else ("state 1", "state units")
        )
        quantity, unit = quantity.format(state=state), unit.format(unit=state_unit)
    scale = 1.0
    if unit in _SI_UNITS:
        largest = max((abs(m) for m in magnitudes), default=0.0)
        factor, prefix = next(((f, p) for f, p in _PREFIXES if largest >= f), (1.0, ""))
        scale, unit = 1.0 / factor, prefix + unit
    return (f"{quantity} ({unit})" if unit else quantity), scale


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


def _curves(ax, run_dirs: Sequence[Path], labels, normalised: bool):
    """Draw each run's mean curve with its 95 % band on ``ax``; return (trials, minutes)
    of the first run (for the interaction-time axis), or None."""
    from lrsel.experiment import normalised_returns
    from lrsel.reference.compute import cached_reference

    first_time = None
    for i, run_dir in enumerate(map(Path, run_dirs)):
        summary = _summary(run_dir)
        reps = _repetitions(run_dir, summary)
        label, period = _run_label(run_dir, summary)
        if labels:
            label = labels[i]
        trials = reps["trial"][0]  # numbered from 1, as in the CSV files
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
    ax.set_xlabel("trial number")
    ax.set_ylabel(SCORE_LABEL if normalised else RETURN_LABEL)
    readable_ticks(ax)
    ax.grid(alpha=0.3)
    if first_time is not None and len(first_time[0]) > 1:
        t, m = first_time
        top = ax.secondary_xaxis(
            "top",
            functions=(lambda x: np.interp(x, t, m), lambda y: np.interp(y, m, t)),
        )
        top.set_xlabel("interaction time (min)")
    return first_time


def _save(fig, out: Path) -> Path:
    import matplotlib.pyplot as plt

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


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_runs(
    run_dirs: Sequence[Path],
    out: Path,
    labels: Sequence[str] | None = None,
    title: str = "",
    normalised: bool = False,
) -> Path:
    """Mean return per trial with its 95 % confidence band for each run, one figure.

    The lower x axis counts trials (from 1, as the CSV files); the upper one shows the
    interaction time (min) of the first run. With an optimal-control reference (shipped
    for the nominal tasks, or ``lrsel reference``) the optimum and the zero policy are drawn
    as reference lines; ``normalised`` plots the score (R − R_zero)/(R_opt − R_zero)
    instead of the return (it needs the reference).
    """
    out = Path(out)
    check_writable(out.parent)
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    _curves(ax, run_dirs, labels, normalised)
    ax.legend(loc="lower right")
    if title:
        ax.set_title(title)
    return _save(fig, out)


def plot_compare(rows: Sequence[dict], out: Path, title: str = "") -> Path:
    """``lrsel compare``'s figure: the learning curves of the compared runs (mean return
    per trial, 95 % bands; left) and, per run, the final return of the exploring learning
    trials and the greedy return after learning, each with its 95 % interval (right).
    ``rows``: ``lrsel.results.compare_rows``."""
    out = Path(out)
    check_writable(out.parent)
    plt = _pyplot()
    fig, (ax, bx) = plt.subplots(
        1, 2, figsize=(11, max(4.2, 1.2 + 0.45 * len(rows))), width_ratios=(3, 2)
    )
    labels = [r["label"] for r in rows]
    _curves(ax, [r["run"] for r in rows], labels, False)
    ax.legend(loc="lower right", fontsize="small")
    y = np.arange(len(rows))
    for key, dy, marker, name in (
        ("final_return", -0.15, "o", "exploring, last 10 % of trials"),
        ("greedy_return", 0.15, "s", "greedy, after learning"),
    ):
        pts = [(i, r) for i, r in enumerate(rows) if r.get(key) is not None]
        if not pts:
            continue
        xs = np.array([r[key] for _, r in pts])
        lo = np.array([np.nan if r[f"{key}_ci95_low"] is None else r[f"{key}_ci95_low"]
                       for _, r in pts])  # fmt: skip
        hi = np.array([np.nan if r[f"{key}_ci95_high"] is None else r[f"{key}_ci95_high"]
                       for _, r in pts])  # fmt: skip
        err = np.nan_to_num(np.vstack([xs - lo, hi - xs]))
        bx.errorbar(xs, y[[i for i, _ in pts]] + dy, xerr=err, fmt=marker, capsize=3, label=name)
    bx.set_yticks(y, labels, fontsize="small")
    bx.invert_yaxis()
    bx.set_xlabel(RETURN_LABEL)
    bx.set_ylabel("run")
    from matplotlib.ticker import MaxNLocator

    bx.xaxis.set_major_locator(MaxNLocator(nbins=4, steps=[1, 2, 2.5, 5, 10]))
    bx.grid(alpha=0.3, axis="x")
    bx.legend(loc="lower right", fontsize="small")
    if title:
        fig.suptitle(title)
    return _save(fig, out)
