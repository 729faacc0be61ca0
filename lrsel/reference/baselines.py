"""Baseline returns per start: the zero-action policy and uniformly random actions."""

from __future__ import annotations

import numpy as np

from lrsel.reference.policy import run_trial


def zero_trials(env, gamma: float) -> list[dict]:
    """One zero-action trial from each start of the task."""
    zero = np.zeros(env.task.spec.action_dim)
    return [
        run_trial(env, lambda k, x: zero, i, gamma)
        for i in range(len(env.task.spec.initial_states))
    ]


def random_trials(env, gamma: float, trials: int = 20, seed: int = 0) -> list[dict]:
    """``trials`` trials per start with actions drawn uniformly from [low, high] each step;
    per start, the mean returns and their standard deviations."""
    spec = env.task.spec
    rng = np.random.default_rng(seed)
    out = []
    for i in range(len(spec.initial_states)):
        runs = [
            run_trial(env, lambda k, x: rng.uniform(spec.action_low, spec.action_high), i, gamma)
            for _ in range(trials)
        ]
        R = np.array([r["return"] for r in runs])
        D = np.array([r["discounted_return"] for r in runs])
        out.append(
            {
                "return": float(R.mean()),
                "return_std": float(R.std(ddof=1)),
                "discounted_return": float(D.mean()),
                "discounted_return_std": float(D.std(ddof=1)),
                "terminated_fraction": float(np.mean([r["terminated"] for r in runs])),
                "trials": trials,
                "seed": seed,
            }
        )
    return out
