"""Gymnasium environments of the lrsel tasks (``pip install 'lrsel[gym]'``).

``import lrsel.gym`` registers

* ``lrsel/PendulumSwingup-v0`` — the DC-motor pendulum swing-up (``pendulum-swingup``);
* ``lrsel/ArmRegulator-v0`` — the friction/backlash arm regulator (``arm-regulator``);

both taking ``variant=`` (any ``lrsel list`` variant or inline effects) and
``render_mode="rgb_array"`` (frames from the model's fixed camera, ``width``/``height``)::

    import gymnasium as gym
    import lrsel.gym  # noqa: F401  (or gym.make("lrsel.gym:lrsel/PendulumSwingup-v0"))
    env = gym.make("lrsel/ArmRegulator-v0", variant="setup")
    obs, info = env.reset(seed=7)

* Observation: the task's observation vector (pendulum [θ, ω], arm [ψ1, ψ̇1, ψ2, ψ̇2]; rad,
  rad/s) as a flat float64 ``Box`` with the finite bounds the task guarantees.
* Action: by default normalised to [−1, 1] per component (× 3 V on the pendulum, × 0.1 N m
  on the arm; ``normalize_actions=False`` gives the task's own units and bounds), float32.
* ``reset(seed=s)`` restarts every random stream as ``lrsel.load(task, variant, seed=s)``
  does (sensor noise and faults included) and the arm's start cycle at its first corner, so
  the same seed and actions give the same episode. ``reset(options={"start": k})`` starts
  in ``initial_states[k]`` (the arm's corners (1, 1), (1, −1), (−1, 1), (−1, −1)); a reset
  without it takes the next start of the documented cycle.
* ``terminated``: the task's termination (the arm leaving ±1.2 rad); ``truncated``: the
  time limit. ``info``: ``state`` (the true task state) and ``applied_action`` (the clipped
  action in the task's units).
"""

from __future__ import annotations

from typing import Any

import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as exc:  # pragma: no cover - depends on the installed extras
    raise ImportError("lrsel.gym needs Gymnasium: pip install 'lrsel[gym]'") from exc

import lrsel
from lrsel.render import render_frame, use_offscreen_gl
from lrsel.seeding import reseed

IDS = {
    "lrsel/PendulumSwingup-v0": "pendulum-swingup",
    "lrsel/ArmRegulator-v0": "arm-regulator",
}


class LrselEnv(gymnasium.Env):
    """A Gymnasium view of ``lrsel.load(task, variant)`` (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        task: str,
        variant: str = "nominal",
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
        normalize_actions: bool = True,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if render_mode is not None:
            use_offscreen_gl()
        self.render_mode = render_mode
        self.width, self.height = int(width), int(height)
        self.env = lrsel.load(task, variant)
        self.task_spec = self.env.task.spec
        obs = self.env.observation_spec()["state"]
        if not (np.isfinite(obs.minimum).all() and np.isfinite(obs.maximum).all()):
            raise ValueError(f"task {task} declares no finite observation bounds")
        self.observation_space = spaces.Box(obs.minimum, obs.maximum, dtype=np.float64)
        low, high = self.task_spec.action_low, self.task_spec.action_high
        if normalize_actions:
            self._centre, self._half = (high + low) / 2, (high - low) / 2
            self.action_space = spaces.Box(-1.0, 1.0, low.shape, dtype=np.float32)
        else:
            self._centre, self._half = np.zeros_like(low), np.ones_like(low)
            self.action_space = spaces.Box(
                low.astype(np.float32), high.astype(np.float32), dtype=np.float32
            )
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.env.control_timestep()}

    def _info(self) -> dict[str, Any]:
        return {
            "state": self.env.task.last_state.copy(),
            "applied_action": self.env.task.applied_action,
        }

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        task = self.env.task
        if seed is not None:
            reseed(self.env, seed)
            task.trial_index = 0
        start = (options or {}).get("start")
        if start is not None:
            n = len(self.task_spec.initial_states)
            if isinstance(start, bool) or not isinstance(start, (int, np.integer)):
                raise ValueError(f"options['start'] must be an int in 0..{n - 1}, got {start!r}")
            if not 0 <= start < n:
                raise ValueError(f"options['start'] must be in 0..{n - 1}, got {start}")
            task.trial_index = int(start)
        ts = self.env.reset()
        return np.array(ts.observation["state"], dtype=np.float64), self._info()

    def step(self, action):
        a = self._centre + self._half * np.asarray(action, dtype=float)
        ts = self.env.step(a)
        terminated = bool(ts.last() and ts.discount == 0.0)
        truncated = bool(ts.last() and not terminated)
        obs = np.array(ts.observation["state"], dtype=np.float64)
        return obs, float(ts.reward), terminated, truncated, self._info()

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        return render_frame(self.env.physics, self.width, self.height)

    def close(self) -> None:
        self.env.close()


for _id, _task in IDS.items():
    if _id not in gymnasium.registry:
        gymnasium.register(id=_id, entry_point="lrsel.gym:LrselEnv", kwargs={"task": _task})
