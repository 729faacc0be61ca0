"""Environment wrappers for the timing and sensing effects of ``lrsel.variants``.

Each wrapper is a ``dm_env.Environment`` around a dm_control ``control.Environment`` (or
another wrapper) that behaves like the environment it wraps:

* every attribute it does not declare itself (``physics``, ``task``, ``control_timestep``,
  ...) is read from, and written to, the wrapped environment;
* ``step()`` after a LAST time step (or before the first ``reset()``) starts a new episode,
  exactly as an explicit ``reset()`` does (dm_env's auto-reset; the action is ignored);
* it pickles and deep-copies (with the wrapped environment) and goes on bit for bit.
"""

from __future__ import annotations

import collections
from typing import ClassVar

import dm_env
import numpy as np

from lrsel.rewards import wrap_angle
from lrsel.spec import TaskSpec


class EnvironmentWrapper(dm_env.Environment):
    """Forward everything to ``env``; subclasses implement ``_reset`` and ``_step``.

    Attributes annotated on a wrapper class (and ``_env``) live on the wrapper; reads and
    writes of any other attribute go to the wrapped environment.
    """

    _env: dm_env.Environment
    _reset_next_step: bool
    _own: ClassVar[frozenset[str]] = frozenset()

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        cls._own = frozenset(n for k in cls.__mro__ for n in vars(k).get("__annotations__", {}))

    def __init__(self, env) -> None:
        self._env = env
        self._reset_next_step = True

    def __getattr__(self, name):
        # Called only for names not found on the wrapper. Special names and a wrapper that
        # is being unpickled or copied (no ``_env`` yet) must not forward: that recursed.
        env = self.__dict__.get("_env")
        if env is None or (name.startswith("__") and name.endswith("__")):
            raise AttributeError(name)
        return getattr(env, name)

    def __setattr__(self, name, value) -> None:
        if name in self._own or hasattr(type(self), name):
            object.__setattr__(self, name, value)
        else:
            setattr(self._env, name, value)

    def reset(self) -> dm_env.TimeStep:
        self._reset_next_step = False
        return self._reset()

    def step(self, action) -> dm_env.TimeStep:
        if self._reset_next_step:
            return self.reset()
        ts = self._step(action)
        self._reset_next_step = ts.last()
        return ts

    def _reset(self) -> dm_env.TimeStep:
        return self._env.reset()

    def _step(self, action) -> dm_env.TimeStep:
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


EnvironmentWrapper._own = frozenset(EnvironmentWrapper.__annotations__)


class DelayedActions(EnvironmentWrapper):
    """Action delay of ``delay`` control steps: the action applied during step k is the one
    chosen at step k − d; during the first d steps of a trial the actuators get zero."""

    delay: int
    _queue: collections.deque

    def __init__(self, env, delay: int) -> None:
        super().__init__(env)
        self.delay = int(delay)
        self._queue = collections.deque()

    def _reset(self) -> dm_env.TimeStep:
        zero = np.zeros(self._env.action_spec().shape)
        self._queue = collections.deque([zero] * self.delay)
        return self._env.reset()

    def _step(self, action) -> dm_env.TimeStep:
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

    spec: TaskSpec
    rng: np.random.Generator
    noise: np.ndarray
    quantisation: float
    faults: float
    fault_offset: float
    fault_length: int
    fd_velocity: bool
    reward_from: str
    angles: np.ndarray
    rates: np.ndarray
    _period: float
    _reward: object
    _fault_left: np.ndarray
    _fault_value: np.ndarray
    _prev_angles: np.ndarray | None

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
        self._prev_angles = None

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
        # The measured state left the range: the safety stop ends the trial (and the next
        # step() starts a new one, as after any LAST step).
        return dm_env.TimeStep(dm_env.StepType.LAST, reward, 0.0, obs)

    def reseed(self, rng: np.random.Generator) -> None:
        """Draw the noise and the faults from ``rng`` from now on."""
        self.rng = rng
        super().reseed(rng)

    def _reset(self) -> dm_env.TimeStep:
        self._fault_left[:] = 0
        self._prev_angles = None
        return self._observed(self._env.reset())

    def _step(self, action) -> dm_env.TimeStep:
        return self._observed(self._env.step(action))
