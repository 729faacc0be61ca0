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
from lrsel.experiment import RunConfig, RunObserver, new_agent, repetition  # noqa: E402
from lrsel.jobs import _agent_from_bytes, _agent_to_bytes  # noqa: E402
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
    and (``observe``: with greedy evaluations of 1 trial after every third of the run, then
    the saved and reloaded agent in greedy mode for as many trials) every step's greedy
    action and the evaluation rows, NaN-padded to the row width."""
    params = agent_class(agent).resolve_params(load_spec(task), {})
    config = RunConfig(task, agent, params, "nominal", trials, 1, seed=0)
    if observe:
        config = RunConfig(task, agent, params, "nominal", trials, 1, 0, trials // 3, 1)
    learner = new_agent(config, 0)
    greedy = Greedy() if observe else None
    result = repetition(config, 0, observer=greedy, agent=learner)
    rows = result.rows
    if observe:  # the trained agent saved, loaded and run greedily (an ``evaluate`` job)
        trained = _agent_from_bytes(agent, _agent_to_bytes(learner))
        trained.greedy = True
        rows = rows + repetition(config, 0, observer=greedy, agent=trained).rows
    width = len(rows[0]) - 1
    evals = [
        np.array([float(v) for v in r if isinstance(v, (int, float))]) for r in result.evaluations
    ]
    extra = [learner.q.theta.ravel(), *(greedy.actions if observe else []), *evals]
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
