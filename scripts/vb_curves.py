"""Learning curves (``run_repetition`` rows) of sarsa and q-learning on both tasks, seed 0,
written as .npy (the curve-identity check of issue 18: compare before/after bit for bit).

    python scripts/vb_curves.py OUT_DIR [--compare REF_DIR]

Each case runs twice: plain, and with an observer (the runner then records every step's
``last_greedy_action``, which is saved too).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import itertools  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from lrsel.agents import agent_class  # noqa: E402
from lrsel.experiment import RunConfig, RunObserver, new_agent, run_repetition  # noqa: E402
from lrsel.spec import load_spec  # noqa: E402

CASES = (("pendulum-swingup", 30), ("arm-regulator", 6))
AGENTS = ("sarsa", "q-learning")


class Greedy(RunObserver):
    """Collects every step's ``last_greedy_action`` (as the runner records it)."""

    def __init__(self) -> None:
        self.actions: list[np.ndarray] = []

    def end_trial(self, record, env, agent) -> None:
        self.actions.append(record.greedy_actions.ravel())


def curves(task: str, agent: str, trials: int, observe: bool) -> np.ndarray:
    """The numeric columns of every row (wall time excluded), then the learned θ flattened
    and (``observe``) every step's greedy action, NaN-padded to the row width."""
    params = agent_class(agent).resolve_params(load_spec(task), {})
    config = RunConfig(task, agent, params, "nominal", trials, 1, seed=0)
    learner = new_agent(config, 0)
    greedy = Greedy() if observe else None
    rows = run_repetition(config, 0, observer=greedy, agent=learner)
    width = len(rows[0]) - 1
    extra = [learner.q.theta.ravel(), *(greedy.actions if observe else [])]
    flat = np.concatenate(extra)
    flat = np.concatenate([flat, np.full(-len(flat) % width, np.nan)]).reshape(-1, width)
    return np.vstack([_rows(rows), flat])


def _rows(rows: list[tuple]) -> np.ndarray:
    return np.array(
        [[np.nan if v in (None, "") else float(v) for j, v in enumerate(r) if j != 6] for r in rows]
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--compare")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    bad = 0
    for (task, trials), agent, observe in itertools.product(CASES, AGENTS, (False, True)):
        name = f"{task}_{agent}{'_observed' if observe else ''}.npy"
        c = curves(task, agent, trials, observe)
        np.save(out / name, c)
        if a.compare:
            ref = np.load(Path(a.compare) / name)
            same = ref.shape == c.shape and np.array_equal(ref, c, equal_nan=True)
            diff = np.nanmax(np.abs(ref - c) / np.maximum(np.abs(ref), 1e-300))
            bad += not same
            what = "identical" if same else f"DIFFER max rel {diff:.3g}"
            print(f"{task:<18} {agent:<11} {'observed' if observe else '':<8} {what}")
    raise SystemExit(1 if bad else 0)


if __name__ == "__main__":
    main()
