"""Learning curves (``run_repetition`` rows) of sarsa and q-learning on both tasks, seed 0,
written as .npy (the curve-identity check of issue 18: compare before/after bit for bit).

    python scripts/vb_curves.py OUT_DIR [--compare REF_DIR]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from lrsel.agents import agent_class  # noqa: E402
from lrsel.experiment import RunConfig, new_agent, run_repetition  # noqa: E402
from lrsel.spec import load_spec  # noqa: E402

CASES = (("pendulum-swingup", 30), ("arm-regulator", 6))
AGENTS = ("sarsa", "q-learning")


def curves(task: str, agent: str, trials: int) -> np.ndarray:
    """The numeric columns of every row (wall time excluded), then the learned θ flattened
    (one extra row, NaN-padded or as several rows)."""
    params = agent_class(agent).resolve_params(load_spec(task), {})
    config = RunConfig(task, agent, params, "nominal", trials, 1, seed=0)
    learner = new_agent(config, 0)
    rows = run_repetition(config, 0, agent=learner)
    theta = learner.q.theta.ravel()
    width = len(rows[0]) - 1
    theta = np.concatenate([theta, np.full(-len(theta) % width, np.nan)]).reshape(-1, width)
    return np.vstack([_rows(rows), theta])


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
    for task, trials in CASES:
        for agent in AGENTS:
            c = curves(task, agent, trials)
            np.save(out / f"{task}_{agent}.npy", c)
            if a.compare:
                ref = np.load(Path(a.compare) / f"{task}_{agent}.npy")
                same = ref.shape == c.shape and np.array_equal(ref, c, equal_nan=True)
                diff = np.nanmax(np.abs(ref - c) / np.maximum(np.abs(ref), 1e-300))
                bad += not same
                print(f"{task:<18} {agent:<11} {'identical' if same else f'DIFFER max rel {diff:.3g}'}")
    raise SystemExit(1 if bad else 0)


if __name__ == "__main__":
    main()
