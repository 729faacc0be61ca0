"""Reference agents without learning: the zero-action and the uniformly random policy."""

from __future__ import annotations

import numpy as np

from lrsel.agents.base import Agent
from lrsel.agents.registry import register


@register("zero", tags=("baseline",))
class ZeroAgent(Agent):
    """Zero action on every step: the free response of the system (no learning)."""

    def act(self, s: np.ndarray) -> np.ndarray:
        self.last_greedy_action = a = np.zeros(self.task.action_dim)
        return a

    def greedy_action(self, s: np.ndarray) -> np.ndarray:
        return np.zeros(self.task.action_dim)


@register("random", tags=("baseline",))
class RandomAgent(Agent):
    """Uniformly random actions within the action bounds (no learning)."""

    def act(self, s: np.ndarray) -> np.ndarray:
        return self.rng.uniform(self.task.action_low, self.task.action_high)
