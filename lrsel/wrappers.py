"""Environment wrappers for the timing and sensing effects of ``lrsel.variants``.

Each wrapper is a ``dm_env.Environment`` around a dm_control ``control.Environment`` (or
another wrapper) and forwards every other attribute (``physics``, ``task``,
``control_timestep``, ...) to it, so agents and the runner see the same interface.
"""

from __future__ import annotations

import collections

import dm_env
import numpy as np

from lrsel.rewards import wrap_angle
from lrsel.spec import TaskSpec


class EnvironmentWrapper(dm_env.Environment):
    """Forward everything to ``env``; subclasses override ``reset`` and ``step``."""

    def __init__(self, env) -> None:
        self._env = env

    def __getattr__(self, name):
        return getattr(self._env, name)

    def reset(self) -> dm_env.TimeStep:
        return self._env.reset()

    def step(self, action) -> dm_env.TimeStep:
        return self._env.step(action)

    def action_spec(self):
        return self._env.action_spec()

    def observation_spec(self):
        return self._env.observation_spec()

    def close(self) -> None:
        self._env.close()

    # -- reseeding (``lrsel.seeding.reseed``) ---------------------------------------------
    def reseed(self, rng: np.random.Generator) -> None:
        """Restart this wrapper's random stream from ``rng`` (a wrapper without randomness
        has none), then the wrappers inside it."""
        if isinstance(self._env, EnvironmentWrapper):
            self._env.reseed(rng)


class DelayedActions(EnvironmentWrapper):
    """Action delay of ``delay`` control steps: the action applied during step k is the one
    chosen at step k − d; during the first d steps of a trial the actuators get zero."""

    def __init__(self, env, delay: int) -> None:
        super().__init__(env)
        self.delay = int(delay)
        self._queue: collections.deque = collections.deque()

    def reset(self) -> dm_env.TimeStep:
        zero = np.zeros(self._env.action_spec().shape)
        self._queue = collections.deque([zero] * self.delay)
        return self._env.reset()

    def step(self, action) -> dm_env.TimeStep:
        self._queue.append(np.array(action, dtype=float))
        return self._env.step(self._queue.popleft())


class Sensors(EnvironmentWrapper):
    """What the agent measures instead of the true state (section 4-2-5, 7-2-1, 7-2-4).

    Per step, from the true state s (``task.last_state``), in this order:

    1. Gaussian noise with standard deviation ``noise`` per component (state units);
    2. angles (components in rad) rounded to the encoder resolution ``quantisation``;
    3. faulty readings: with probability ``faults`` per angle and sample a reading jumps by
       ± ``fault_offset`` rad (random sign) for ``fault_length`` consecutive samples;
    4. with ``fd_velocity``, each angular velocity is replaced by the finite difference of
       its measured angle over the control period (0 on the first sample of a trial);
    5. periodic components wrapped, then the task's observation saturation.

    ``reward_from="observed"`` recomputes reward and termination from the measurement (as
    on the real setups, whose safety stop read the sensors, section 7-2-4); the default
    ``"true"`` keeps the simulator's reward of the true state. All randomness comes from
    ``rng`` (the run's seeded generator), so one seed gives the same faults.
    """

    def __init__(
        self,
        env,
        spec: TaskSpec,
        rng: np.random.Generator,
        noise: tuple[float, ...] = (0.0,),
        quantisation: float = 0.0,
        faults: float = 0.0,
        fault_offset: float = 1.5,
        fault_length: int = 1,
        fd_velocity: bool = False,
        reward_from: str = "true",
    ) -> None:
        super().__init__(env)
        self.spec = spec
        self.rng = rng
        self.noise = np.broadcast_to(np.asarray(noise, dtype=float), (spec.state_dim,)).copy()
        self.quantisation = float(quantisation)
        self.faults, self.fault_offset = float(faults), float(fault_offset)
        self.fault_length = max(1, int(fault_length))
        self.fd_velocity = bool(fd_velocity)
        self.reward_from = reward_from
        units = np.array(spec.state_units)
        self.angles = np.flatnonzero(units == "rad")
        self.rates = np.flatnonzero(units == "rad/s")
        self._period = env.control_timestep()
        self._reward = env.task.reward_function
        self._fault_left = np.zeros(len(self.angles), dtype=int)
        self._fault_value = np.zeros(len(self.angles))
        self._prev_angles: np.ndarray | None = None
        self._done = False

    def measure(self, s: np.ndarray) -> np.ndarray:
        """One sensor reading of the true state ``s`` (advances the fault and FD memory)."""
        x = np.array(s, dtype=float)
        if self.noise.any():
            x += self.rng.normal(0.0, 1.0, x.shape) * self.noise
        ang = self.angles
        if self.quantisation > 0:
            x[ang] = np.round(x[ang] / self.quantisation) * self.quantisation
        if self.faults > 0:
            start = (self._fault_left == 0) & (self.rng.random(len(ang)) < self.faults)
            signs = self.rng.choice((-1.0, 1.0), len(ang))
            self._fault_value[start] = signs[start] * self.fault_offset
            self._fault_left[start] = self.fault_length
            active = self._fault_left > 0
            x[ang[active]] += self._fault_value[active]
            self._fault_left[active] -= 1
        if self.fd_velocity:
            if self._prev_angles is None:
                x[self.rates] = 0.0
            else:
                d = x[ang] - self._prev_angles
                periodic = self.spec.periodic[ang]
                d[periodic] = wrap_angle(d[periodic])
                x[self.rates] = d / self._period
            self._prev_angles = x[ang].copy()
        p = self.spec.periodic
        x[p] = wrap_angle(x[p])
        lim = self.spec.observation_limit
        return np.clip(x, -lim, lim)

    def _observed(self, ts: dm_env.TimeStep) -> dm_env.TimeStep:
        x = self.measure(self._env.task.last_state)
        obs = collections.OrderedDict(state=x)
        if ts.first() or self.reward_from == "true":
            return ts._replace(observation=obs)
        reward = self._reward.of_wrapped(x, self._env.task.applied_action)
        if ts.last() or not self._reward.is_terminal_state(x):
            return ts._replace(observation=obs, reward=reward)
        self._done = True  # the measured state left the range: the safety stop ends the trial
        return dm_env.TimeStep(dm_env.StepType.LAST, reward, 0.0, obs)

    def reseed(self, rng: np.random.Generator) -> None:
        """Draw the noise and the faults from ``rng`` from now on."""
        self.rng = rng
        super().reseed(rng)

    def reset(self) -> dm_env.TimeStep:
        self._fault_left[:] = 0
        self._prev_angles = None
        self._done = False
        return self._observed(self._env.reset())

    def step(self, action) -> dm_env.TimeStep:
        if self._done:
            return self.reset()
        return self._observed(self._env.step(action))
