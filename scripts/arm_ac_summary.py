"""Summarise actor-critic runs on the arm: zero-action return, first-5 and last-10 means.

Usage: ``python scripts/arm_ac_summary.py RUN_FOLDER [RUN_FOLDER ...]`` prints one markdown
row per run folder (agent, trials x reps, zero-action return, mean return of the first 5 and
of the last 10 trials over all repetitions with the range of the repetitions' last-10 means,
mean steps and terminations of the last 10 trials, and how many repetitions learned a
regulator: last 10 above the zero action and the first 5 by 10⁴, at most 2 of them at a
stop: ``lrsel.analysis.learned_a_regulator``, the arm's slow check) and the mean
return of the greedy trials after learning (``--eval-trials``; nan without them). The evidence
table of docs/results/actor-critic-arm.md is made with it.
"""

from __future__ import annotations

import sys
from collections import defaultdict

import numpy as np

from lrsel.analysis import learned_a_regulator
from lrsel.errors import UserError
from lrsel.experiment import zero_action_returns
from lrsel.results import load_run, load_runs


def summary_row(folder: str) -> str:
    rows = load_runs([folder])
    by_rep: dict[int, list[tuple[int, float, int, int]]] = defaultdict(list)
    for r in rows:
        by_rep[r["rep"]].append((r["trial"], r["return"], r["steps"], r["terminated"]))
    reps = sorted(by_rep)
    curves = np.array([[x[1] for x in sorted(by_rep[k])] for k in reps])
    steps = np.array([[x[2] for x in sorted(by_rep[k])] for k in reps])
    term = np.array([[x[3] for x in sorted(by_rep[k])] for k in reps])
    agent = rows[0]["agent"]
    task = rows[0]["task"]
    zero = float(np.mean(zero_action_returns(task, rows[0]["variant"])))
    first5, last10 = curves[:, :5].mean(), curves[:, -10:].mean()
    per_rep = curves[:, -10:].mean(axis=1)
    learned = learned_a_regulator(curves, term, zero)
    greedy = [r["return"] for r in load_run(folder, "eval")]
    return (
        f"| `{agent}` | {curves.shape[1]} × {len(reps)} | {zero:.0f} | {first5:.0f} | "
        f"{last10:.0f} | {per_rep.min():.0f} … {per_rep.max():.0f} | "
        f"{steps[:, -10:].mean():.0f} | {term[:, -10:].mean():.2f} | "
        f"{learned.sum()}/{len(reps)} | {np.mean(greedy) if greedy else float('nan'):.0f} |"
    )


HEADER = (
    "| agent | trials × reps | zero action | first 5 | last 10 | last 10, per rep (min … max)"
    " | steps, last 10 | terminated, last 10 | learned a regulator | greedy |"
    "\n|---|---|---|---|---|---|---|---|---|---|"
)

if __name__ == "__main__":
    if not sys.argv[1:] or sys.argv[1] in ("-h", "--help"):
        print(__doc__.strip())
        sys.exit(0 if sys.argv[1:] else 2)
    try:
        rows = [summary_row(folder) for folder in sys.argv[1:]]
    except UserError as exc:
        sys.exit(f"arm_ac_summary.py: {exc}")
    print(HEADER)
    print("\n".join(rows))
