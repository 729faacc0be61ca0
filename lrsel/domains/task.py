"""``SpecTask``: a dm_control task whose rewards, resets and limits come from a ``TaskSpec``."""

from __future__ import annotations

import collections

import numpy as np
from dm_control.suite import base
from dm_env import specs

from lrsel.rewards import QuadraticReward
from lrsel.spec import TaskSpec


class SpecTask(base.Task):
    """The task of a ``TaskSpec`` on any domain ``Physics`` with ``state()``/``set_state()``.

    * Reset: trial k starts in ``spec.initial_states[k % len]`` (the arm cycles through its
      four corners, one block of four trials at a time; the pendulum always hangs down).
    * Action: must be finite and of the action's shape; it is clipped to [low, high] before
      it reaches the actuators, and the clipped action is what the reward penalises.
    * Observation: ``{"state": s}`` with s the task state (periodic components wrapped)
      saturated to ± ``spec.observation_limit``.
    * Reward: ``QuadraticReward`` of the true next state (not the saturated observation),
      read once per step in ``after_step``.
    * Termination: leaving the spec's termination range ends the trial with discount 0.
    """

    def __init__(self, spec: TaskSpec, random=None) -> None:
        super().__init__(random=random)
        self.spec = spec
        self.reward_function = QuadraticReward.from_spec(spec)
        self.trial_index = 0
        self._action = np.zeros(spec.action_dim)
        self._low, self._high = spec.action_low, spec.action_high
        self._obs_limit = spec.observation_limit
        self._saturate = bool(np.isfinite(spec.observation_limit).any())
        self._state = np.zeros(spec.state_dim)
        self._terminal = False
        self._action_spec = specs.BoundedArray(
            (spec.action_dim,), float, spec.action_low, spec.action_high, name="action"
        )

    def action_spec(self, physics) -> specs.BoundedArray:
        return self._action_spec

    def initialize_episode(self, physics) -> None:
        starts = self.spec.initial_states
        physics.set_state(starts[self.trial_index % len(starts)])
        self.trial_index += 1
        self._action[:] = 0.0
        super().initialize_episode(physics)  # calls after_step, which reads the state

    def before_step(self, action, physics) -> None:
        a = np.asarray(action, dtype=float)
        if a.shape != self._action.shape:
            if a.size != self._action.size:
                shape = np.shape(action)
                raise ValueError(f"action must have shape {self._action.shape}, got {shape}")
            a = a.reshape(self._action.shape)
        np.clip(a, self._low, self._high, out=self._action)
        if not np.isfinite(self._action.sum()):
            raise ValueError(f"action must be finite, got {a.tolist()}")
        physics.set_control(self._action)

    def after_step(self, physics) -> None:
        self._state = physics.state()
        self._terminal = self.reward_function.is_terminal_state(self._state)
        super().after_step(physics)

    @property
    def last_state(self) -> np.ndarray:
        """The true task state after the last step (or reset), not saturated."""
        return self._state

    @property
    def applied_action(self) -> np.ndarray:
        """The clipped action of the last step."""
        return self._action.copy()

    def get_observation(self, physics) -> collections.OrderedDict:
        s = physics.state()
        if self._saturate:
            np.clip(s, -self._obs_limit, self._obs_limit, out=s)
        return collections.OrderedDict(state=s)

    def get_reward(self, physics) -> float:
        return self.reward_function.of_wrapped(self._state, self._action)

    def get_termination(self, physics) -> float | None:
        return 0.0 if self._terminal else None
