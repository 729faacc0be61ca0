"""Aggregating repetitions: per-trial means with t confidence intervals, and learning figures."""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from lrsel.errors import UserError

AGGREGATE_COLUMNS = (
    "trial", "mean", "ci95_low", "ci95_high", "min", "max",
    "discounted_mean", "success_rate", "mean_steps", "interaction_s",
)  # fmt: skip


def read_repetitions(
    run_dir: Path, reps: Sequence[int] | None = None, trials: int | None = None
) -> dict[str, np.ndarray]:
    """Stack the per-repetition CSVs of a run (``reps``: only these repetitions; default all
    ``rep-*.csv``): each numeric column as an array (reps, trials), cut to the shortest
    repetition; an empty field (a metric not defined for that trial) reads as NaN, the
    identity columns (``IDENTITY_COLUMNS``) are left out. A file that cannot be read as one,
    or has not ``trials`` rows, is a ``UserError``."""
    from lrsel.experiment import IDENTITY_COLUMNS

    if reps is None:
        files = sorted(Path(run_dir).glob("rep-[0-9][0-9][0-9].csv"))
    else:
        files = [Path(run_dir) / f"rep-{r:03d}.csv" for r in reps]
    if not files:
        raise UserError(f"no rep-*.csv files in {run_dir}")
    columns: dict[str, list[list[float]]] = {}
    for path in files:
        try:
            with open(path) as f:
                rows = list(csv.DictReader(f))
            if not rows or (trials is not None and len(rows) != trials):
                raise ValueError(f"{len(rows)} rows, expected {trials or 'some'}")
            for key in rows[0]:
                if key not in IDENTITY_COLUMNS:
                    values = [float(r[key]) if r[key] != "" else math.nan for r in rows]
                    columns.setdefault(key, []).append(values)
        except (OSError, ValueError, TypeError, KeyError, csv.Error) as exc:
            raise UserError(f"{path} is damaged ({exc})") from None
    if "trial" not in columns or "return" not in columns:
        raise UserError(f"{files[0]} is damaged (no trial or return column)")
    n = min(len(v) for v in columns["trial"])
    return {k: np.array([row[:n] for row in v]) for k, v in columns.items()}


def mean_ci(x: np.ndarray, level: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean over axis 0 and the ``level`` confidence interval of the mean (Student t).

    With a single repetition the interval is undefined (NaN; ``null`` in JSON files).
    """
    x = np.asarray(x, dtype=float)
    mean = x.mean(axis=0)
    n = x.shape[0]
    if n < 2:
        nan = np.full_like(mean, np.nan)
        return mean, nan, nan
    half = stats.t.ppf(0.5 + level / 2, n - 1) * x.std(axis=0, ddof=1) / np.sqrt(n)
    return mean, mean - half, mean + half


def first_trial_with(flags: np.ndarray) -> np.ndarray:
    """Per repetition, the first trial (1-based) whose flag is set, e.g. M3 (THESIS-AC §0.6)
    from ``reached_top``: ``flags`` ``(R, T)``, NaN (a trial without the metric) counts as
    unset; NaN for a repetition whose flag was never set."""
    hit = np.nan_to_num(np.asarray(flags, dtype=float)) > 0.5
    first = np.argmax(hit, axis=1) + 1.0
    first[~hit.any(axis=1)] = np.nan
    return first


def learned_a_regulator(returns: np.ndarray, at_stop: np.ndarray, zero_return: float) -> np.ndarray:
    """Per repetition (trials on the last axis): whether the arm agent learned a regulator.

    A policy that drives a joint into its stop at once ends the trial with the stop's −4·10⁴
    after a few steps: above the zero action's return, a trap. The mean of the last 10 trials
    beating ``zero_return`` and the mean of the first 5 by 10⁴, with at most 2 of those 10
    trials ended at a stop (``at_stop``), asks for a regulator instead
    (docs/results/actor-critic-arm.md). ``()`` for one curve, ``(R,)`` for ``(R, T)``.
    """
    returns, at_stop = np.asarray(returns, dtype=float), np.asarray(at_stop)
    last = returns[..., -10:].mean(axis=-1)
    return (
        (last > zero_return + 1e4)
        & (last > returns[..., :5].mean(axis=-1) + 1e4)
        & (at_stop[..., -10:].sum(axis=-1) <= 2)
    )


def aggregate(reps: dict[str, np.ndarray], control_period: float) -> list[tuple]:
    """Rows of ``AGGREGATE_COLUMNS``, one per trial."""
    ret = reps["return"]
    mean, lo, hi = mean_ci(ret)
    steps = reps["steps"].mean(axis=0)
    interaction = np.cumsum(steps) * control_period
    cols = (
        reps["trial"][0].astype(int), mean, lo, hi, ret.min(axis=0), ret.max(axis=0),
        reps["discounted_return"].mean(axis=0), reps["success"].mean(axis=0), steps, interaction,
    )  # fmt: skip
    return [tuple(c[i].item() for c in cols) for i in range(ret.shape[1])]


def learning_summary(reps: dict[str, np.ndarray], control_period: float) -> dict[str, Any]:
    """Final return, learning speed and success of a run (issue 4's summary figures).

    * final return: mean over repetitions and over the last 10 % of trials (at least one);
    * ``trials_to_90pct``: the first trial (1-based) at which the mean curve has come 90 % of
      the way from its first-trial value to the final return, and the mean interaction time
      (s) up to and including that trial;
    * success rate over the final 10 % of trials.
    """
    ret = reps["return"]
    n_trials = ret.shape[1]
    tail = max(1, int(round(0.1 * n_trials)))
    curve = ret.mean(axis=0)
    final = float(curve[-tail:].mean())
    first = float(curve[0])
    target = first + 0.9 * (final - first)
    reached = curve >= target if final >= first else curve <= target
    k = int(np.argmax(reached)) if reached.any() else n_trials - 1
    steps = reps["steps"].mean(axis=0)
    _, lo, hi = mean_ci(ret[:, -tail:].mean(axis=1, keepdims=True))
    return {
        "reps": int(ret.shape[0]),
        "trials": int(n_trials),
        "final_return": final,
        "final_return_ci95": [float(lo[0]), float(hi[0])],
        "final_trials": tail,
        "first_trial_return": first,
        "trials_to_90pct": k + 1,
        "interaction_s_to_90pct": float(np.sum(steps[: k + 1]) * control_period),
        "final_success_rate": float(reps["success"][:, -tail:].mean()),
        "total_interaction_s": float(np.sum(steps) * control_period),
    }
