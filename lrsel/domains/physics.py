"""``TaskPhysics``: a domain's dm_control ``Physics`` with accessors for the task state.

Two kinds of state, two pairs of names:

* the **task state** s, the NumPy vector the task is defined on (angles and their rates):
  ``task_state()`` and ``set_task_state(s)``; ``state()`` is an alias of the getter;
* dm_control's **full physics state** (every ``qpos``, ``qvel``, ``act``):
  ``get_state()`` and ``set_state(x)``, inherited unchanged, so that
  ``physics.set_state(physics.get_state())`` restores any model (a planner's snapshot).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from dm_control import mujoco


class TaskPhysics(mujoco.Physics):
    """Base class of the domains' physics; subclasses name the task state's components
    (``state_names``) and implement ``task_state`` and ``_write_task_state``."""

    state_names: ClassVar[tuple[str, ...]] = ()

    def task_state(self) -> np.ndarray:
        """The task state s (a new array, state units)."""
        raise NotImplementedError

    def state(self) -> np.ndarray:
        """Alias of ``task_state()``."""
        return self.task_state()

    def set_task_state(self, state) -> None:
        """Put the model in task state ``state`` (state units) and recompute the derived
        quantities (``mj_forward``)."""
        s = np.asarray(state, dtype=float)
        n = len(self.state_names)
        if s.shape != (n,) or not np.all(np.isfinite(s)):
            names = ", ".join(self.state_names)
            raise ValueError(f"task state must be {n} finite numbers [{names}], got {state!r}")
        self._write_task_state(s)
        self.forward()

    def _write_task_state(self, s: np.ndarray) -> None:
        raise NotImplementedError
