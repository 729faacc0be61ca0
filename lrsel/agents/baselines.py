"""Reference agents without learning: the zero-action and the uniformly random policy."""

from __future__ import annotations

import numpy as np

from lrsel.agents.base import Agent


class ZeroAgent(Agent):
    """Always applies a = 0 (the free response of the system)."""

    name = "zero"
    description = "zero action on every step (no learning)"

    def act(self, s: np.ndarray) -> np.ndarray:
        return np.zeros(self.task.action_dim)


class RandomAgent(Agent):
    """Draws every action uniformly from the action box [low, high] (no learning)."""

    name = "random"
    description = "uniformly random actions within the bounds (no learning)"

    def act(self, s: np.ndarray) -> np.ndarray:
        return self.rng.uniform(self.task.action_low, self.task.action_high)
