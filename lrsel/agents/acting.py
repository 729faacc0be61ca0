"""How VGBP and MLAC turn their deterministic greedy action into the action sent.

Both act on a state the learned process model may predict ahead (``predictor=model``,
``lrsel.predictor``: d steps from the measurement and the d actions already sent, 6-7-1),
and add Gaussian exploration noise 𝒩(0, σ²) on every ``explore_every``-th step of a trial,
clipping to the action box (Alg. 6.1 lines 14-15; Table 6-2's "once every three time
steps"). With a delay, the transition from s to s' was driven by the action sent d steps
before, which ``applied`` returns for the model to learn from.
"""

from __future__ import annotations

import numpy as np

from lrsel import kernels
from lrsel.arrays import clip
from lrsel.predictor import ModelPredictor, predictor_steps

__all__ = ["PredictedNoisyActing"]


class PredictedNoisyActing:
    """Mixin for an ``Agent`` with ``self.model`` (a ``ProcessModel``), ``self.low``,
    ``self.high`` and the parameters of ``exploration_params`` and ``predictor_params``;
    call ``init_acting`` at the end of ``__init__``."""

    def init_acting(self) -> None:
        self._step = 0
        self._applied = None
        self.predictor = self._make_predictor({}) if self.p["predictor"] == "model" else None

    def _make_predictor(self, effects) -> ModelPredictor:
        return ModelPredictor(
            self.model.predict, predictor_steps(self.p, effects), self.task.action_dim,
            self.low, self.high,
        )  # fmt: skip

    def bind_variant(self, effects) -> None:
        if self.predictor is not None:
            self.predictor = self._make_predictor(effects)

    def begin_trial(self, s0: np.ndarray) -> None:
        self._step = 0
        if self.predictor is not None:
            self.predictor.reset()

    def perceived(self, s: np.ndarray) -> np.ndarray:
        """The state to act on: the measurement, or the model's prediction d steps ahead."""
        return s if self.predictor is None else self.predictor.predict(s)

    def sent(self, a: np.ndarray) -> np.ndarray:
        """The action sent for the greedy action ``a`` (which is kept as the last greedy
        action): with exploration noise on every ``explore_every``-th learning step."""
        self.last_greedy_action = a
        self._step += 1
        if not (self.greedy or (self._step - 1) % self.p["explore_every"] != 0):
            noise = self.rng.normal(0.0, self.p["sigma"], self.task.action_dim)
            if kernels.ENABLED:  # clip(a + noise) fused, into the new noise array
                kernels.clipped_noisy(noise, a, self.low, self.high)
                a = noise
            else:
                a = clip(a + noise, self.low, self.high)
        if self.predictor is not None:
            self._applied = self.predictor.send(a)
        return a

    def applied(self, a: np.ndarray) -> np.ndarray:
        """The action that drove the last transition: ``a`` itself, or with the predictor
        the one sent d steps before."""
        return a if self.predictor is None else self._applied
