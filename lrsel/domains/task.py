"""``SpecTask``: a dm_control task whose rewards, resets and limits come from a ``TaskSpec``."""

from __future__ import annotations

import collections

import numpy as np
from dm_control.suite import base
from dm_env import specs

from lrsel.arrays import clip
from lrsel.rewards import QuadraticReward
from lrsel.spec import TaskSpec


def observation_bounds(spec: TaskSpec) -> specs.BoundedArray:
    """The bounds the observation pipeline guarantees, per state component: [−π, π] where
    the component is wrapped, ± ``observation_limit`` where it is saturated (both hold for
    every variant: the sensor wrapper wraps and saturates its readings the same way), else
    ±inf."""
    high = np.asarray(spec.observation_limit, dtype=float).copy()
    high[spec.periodic] = np.minimum(high[spec.periodic], np.pi)
    return specs.BoundedArray((spec.state_dim,), np.float64, -high, high, name="state")


class SpecTask(base.Task):
    """The task of a ``TaskSpec`` on any domain ``TaskPhysics`` (``task_state()`` and
    ``set_task_state()``).

    * Reset: trial k starts in ``spec.initial_states[k % len]`` (the arm cycles through its
      four corners, one block of four trials at a time; the pendulum always hangs down).
      ``trial_index`` is the k of the next reset.
    * Action: must be finite and of the action's shape; it is clipped to [low, high] before
      it reaches the actuators, and the clipped action is what the reward penalises.
    * Observation: ``{"state": s}`` with s the task state (periodic components wrapped)
      saturated to ± ``spec.observation_limit``. Its spec is a ``BoundedArray``: [−π, π]
      for a periodic component, ± the limit for a saturated one, ±inf otherwise.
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
        self._neg_obs_limit = -spec.observation_limit
        self._saturate = bool(np.isfinite(spec.observation_limit).any())
        self._state = np.zeros(spec.state_dim)
        self._terminal = False
        self._action_spec = specs.BoundedArray(
            (spec.action_dim,), float, spec.action_low, spec.action_high, name="action"
        )
        self._observation_spec = collections.OrderedDict(state=observation_bounds(spec))

    def action_spec(self, physics) -> specs.BoundedArray:
        return self._action_spec

    def observation_spec(self, physics) -> collections.OrderedDict:
        return self._observation_spec

    def reseed(self, random: np.random.RandomState) -> None:
        """Replace the task's random state (dm_control's ``task.random``)."""
        self._random = random

    def initialize_episode(self, physics) -> None:
        starts = self.spec.initial_states
        physics.set_task_state(starts[self.trial_index % len(starts)])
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
        clip(a, self._low, self._high, out=self._action)
        if not np.isfinite(self._action.sum()):
            raise ValueError(f"action must be finite, got {a.tolist()}")
        physics.set_control(self._action)

    def after_step(self, physics) -> None:
        self._state = physics.task_state()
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
        s = physics.task_state()
        if self._saturate:
            clip(s, self._neg_obs_limit, self._obs_limit, out=s)
        return collections.OrderedDict(state=s)

    def get_reward(self, physics) -> float:
        return self.reward_function.of_wrapped(self._state, self._action)

    def get_termination(self, physics) -> float | None:
        return 0.0 if self._terminal else None
