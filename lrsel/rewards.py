"""Reward functions that agents may use (VGBP needs R and its action gradient, eq. 6-28)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from lrsel import kernels
from lrsel.spec import TaskSpec, Termination


def wrap_angle(x: np.ndarray | float) -> np.ndarray | float:
    """Wrap an angle in rad to [−π, π)."""
    return (x + np.pi) % (2.0 * np.pi) - np.pi


_PI, _TAU = np.pi, 2.0 * np.pi


def wrap_angles_at(x: np.ndarray, indices: Sequence[int]) -> np.ndarray:
    """Wrap ``x[j]`` to [−π, π) in place for every ``j`` in ``indices`` (a list of ints);
    returns ``x``. The same values as :func:`wrap_angle` bit for bit (the same IEEE double
    floor remainder), element by element: a masked NumPy wrap of one or two entries costs
    several times more."""
    for j in indices:
        x[j] = (x[j] + _PI) % _TAU - _PI
    return x


def angle_periods(periodic) -> list[float | None]:
    """Per component: 2π for a wrapped angle, ``None`` otherwise (LLR ``periods``)."""
    return [2.0 * np.pi if p else None for p in periodic]


class QuadraticReward:
    """r(k+1) = −s(k+1)ᵀ Q s(k+1) − a(k)ᵀ P a(k)  (eqs. 4-12, 6-38), Q and P diagonal.

    Periodic state components are wrapped to [−π, π) before the penalty. If the task has a
    ``termination`` range, a next state outside it earns ``termination.reward`` instead.
    Works on one transition (s of shape (n,), a of shape (m,)) or a batch (leading axis).
    """

    def __init__(
        self,
        Q: np.ndarray,
        P: np.ndarray,
        periodic: np.ndarray,
        termination: Termination | None = None,
    ) -> None:
        self.Q = np.asarray(Q, dtype=float)
        self.P = np.asarray(P, dtype=float)
        self.periodic = np.asarray(periodic, dtype=bool)
        self.termination = termination
        self._term_index = list(termination.state_index) if termination else []
        self._periodic_index = np.flatnonzero(self.periodic).tolist()

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if "_periodic_index" not in state:  # pickled before the index existed
            self._periodic_index = np.flatnonzero(self.periodic).tolist()

    @classmethod
    def from_spec(cls, spec: TaskSpec) -> QuadraticReward:
        return cls(spec.reward_Q, spec.reward_P, spec.periodic, spec.termination)

    def wrap(self, s: np.ndarray) -> np.ndarray:
        """``s`` with its periodic components wrapped to [−π, π) (a new array; ``s`` itself
        when nothing is periodic). The operations of :func:`wrap_angle`, in place on each
        periodic column of the copy (one compiled loop with the kernels): a boolean-mask
        gather and scatter cost more."""
        index = self._periodic_index
        if not index:
            return s
        s = np.array(s, dtype=float, order="C")
        if kernels.ENABLED and s.shape[-1] == self.periodic.shape[0]:
            kernels.wrap_periodic(s.reshape(-1, s.shape[-1]), self.periodic)
            return s
        for j in index:
            col = s[..., j]  # a view, 0-d for one state
            col += _PI
            np.remainder(col, _TAU, out=col)
            col -= _PI
        return s

    def is_terminal(self, s_next: np.ndarray) -> np.ndarray | bool:
        """True where ``s_next`` has left the termination range (never, without one)."""
        t = self.termination
        if t is None:
            return np.zeros(np.shape(s_next)[:-1], dtype=bool) if np.ndim(s_next) > 1 else False
        x = np.asarray(s_next)[..., self._term_index]
        return np.any((x <= t.low) | (x >= t.high), axis=-1)

    def __call__(self, s: np.ndarray, a: np.ndarray, s_next: np.ndarray) -> np.ndarray | float:
        """The reward of the transition (s, a, s'); s is unused by this form."""
        x = self.wrap(np.asarray(s_next, dtype=float))
        a = np.asarray(a, dtype=float)
        r = -np.sum(self.Q * x * x, axis=-1) - np.sum(self.P * a * a, axis=-1)
        if self.termination is None:
            return r
        return np.where(self.is_terminal(s_next), self.termination.reward, r)

    def is_terminal_state(self, x_next: np.ndarray) -> bool:
        """Fast ``is_terminal`` for one state (n,)."""
        t = self.termination
        if t is None:
            return False
        x = x_next[self._term_index]
        return bool(x.min() <= t.low or x.max() >= t.high)

    def of_wrapped(self, x_next: np.ndarray, a: np.ndarray) -> float:
        """Fast path for one step: ``x_next`` already wrapped, shape (n,); ``a`` shape (m,)."""
        if self.termination is not None and self.is_terminal_state(x_next):
            return self.termination.reward
        return float(-(x_next * x_next) @ self.Q - (a * a) @ self.P)

    def action_gradient(self, s: np.ndarray, a: np.ndarray, s_next: np.ndarray) -> np.ndarray:
        """∂r/∂a at fixed s' = −2 P a (the action penalty's gradient)."""
        return -2.0 * self.P * np.asarray(a, dtype=float)

    def state_gradient(self, s_next: np.ndarray) -> np.ndarray:
        """∂r/∂s' = −2 Q s' (wrapped), away from the termination boundary."""
        return -2.0 * self.Q * self.wrap(np.asarray(s_next, dtype=float))
