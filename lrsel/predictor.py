"""Model predictor: act on the state the system will be in when the action takes effect.

The thesis' real pendulum had a delay between measuring the state and applying the action
computed from it; its agent used the learned process model "as a predictor" (6-7-1, 8-2),
so that it acted on the predicted state instead of the measured one. With a pure delay of d
control steps (``lrsel.wrappers.DelayedActions``: the action applied during step k is the
one chosen at step k − d, zero during the first d steps of a trial), the action chosen now
acts from s(k + d), and

    ŝ(k + d) = f(… f(f(s(k), a(k − d)), a(k − d + 1)) …, a(k − 1))

needs only the last measurement and the d actions already sent, which the agent knows. f
is any one-step model ``f(s, a) → s'`` (the agent's learned LLR model, eq. 6-29, or for
tests the true dynamics). With f exact this is the state an undelayed system would be in.

:class:`ModelPredictor` keeps the queue of sent actions; an agent calls :meth:`predict`
before choosing and :meth:`send` with the action it returns, which gives back the action
the plant applies during this step (what the agent's model must learn from: with a delay
the action chosen at k is not the one that moved s(k) to s(k + 1)).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

__all__ = ["ModelPredictor", "predictor_steps"]

StepModel = Callable[[np.ndarray, np.ndarray], np.ndarray]


def predictor_steps(params: Mapping[str, Any], effects: Mapping[str, Any]) -> int:
    """d for a run: ``predictor_steps`` if set, else the variant's ``delay`` effect (0)."""
    d = int(params.get("predictor_steps", -1))
    return int(effects.get("delay", 0)) if d < 0 else d


class ModelPredictor:
    """d-step prediction through a one-step model from the last measurement and the queue of
    the d actions already sent (see the module docstring).

    Parameters
    ----------
    model:
        ``f(s, a) → s'`` for one state ``(n,)`` and action ``(m,)``.
    steps:
        d ``>= 0``; 0 predicts nothing (``predict(s)`` is ``s`` itself).
    action_dim:
        m.
    low, high:
        The action box: sent actions are stored clipped, as the plant applies them.
    """

    def __init__(
        self,
        model: StepModel,
        steps: int,
        action_dim: int,
        low: np.ndarray,
        high: np.ndarray,
    ) -> None:
        if int(steps) < 0:
            raise ValueError(f"steps: expected an integer >= 0, got {steps}")
        self.model = model
        self.steps = int(steps)
        self.low, self.high = np.asarray(low, float), np.asarray(high, float)
        self.queue = np.zeros((self.steps, int(action_dim)))

    def reset(self) -> None:
        """A trial starts: nothing sent yet, the plant applies zeros for d steps."""
        self.queue[:] = 0.0

    def predict(self, s: np.ndarray) -> np.ndarray:
        """ŝ(k + d) from the measurement s(k) and the queued actions a(k − d) … a(k − 1)."""
        for a in self.queue:
            s = self.model(s, a)
        return s

    def send(self, a: np.ndarray) -> np.ndarray:
        """Queue the action chosen now; returns the action the plant applies this step."""
        a = np.clip(np.asarray(a, float), self.low, self.high)
        if self.steps == 0:
            return a
        applied = self.queue[0].copy()
        self.queue[:-1] = self.queue[1:]
        self.queue[-1] = a
        return applied
