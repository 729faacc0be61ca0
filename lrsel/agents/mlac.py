"""Model-Learning Actor-Critic, MLAC (thesis section 6-4-2, eqs. 6-15 to 6-19; Grondman).

Three LLR approximators with Table 6-2's settings: an actor π(s) (memory of (s, a)
samples, K_a = 9), the critic V(s) of ``vgbp-llr`` (``lrsel.critics.LlrCritic``) and the
process model s' = β_s s + β_a a + β_b of ``vgbp-llr`` (``lrsel.process_model``) — "MLAC
and VGBP differ only in the action selection", so both get the same critic and model.

Per step, after the transition (s, a, r, s'):

    (β_s, β_a, β_b) ← model fit at (s, π(s)),  ŝ' = β_s s + β_a π(s) + β_b      (eq. 6-29)
    g ← ∂V/∂s(ŝ') β_a                       ∂ρ/∂a through the model      (eq. 6-19)
    insert (s, a) in the actor memory; a_i ← clip(a_i + α_a g) for the K_a actor
        neighbours of s and the new sample                                (eq. 6-18)
    critic TD(λ) update with δ = r + γV(s') − V(s)                        (eqs. 6-15..6-17)
    insert [s a | s'] in the model memory

and the action is clip(π(s) + ε), ε ~ N(0, σ²) on every ``explore_every``-th step (6-7-1:
"once every three time steps" for MLAC and VGBP), π(s) = clip(LLR fit of the actor at s).

The LLR actor's update is not in the thesis. It was checked against Grondman's own
implementation of MLAC (his C++ ``acrl`` toolbox, ``mlac`` and ``LocLinReg::update``, read
for the facts): the actor's stored outputs are moved with the same eligibility-trace
write as the critic's, with λ_a = 0 (Table 6-2), i.e. the neighbours of s found *before*
the new sample is inserted, plus the new sample, each by α_a times the gradient, then
saturated to the action bounds; the stored sample is the applied (explored) action; the
model is queried at the policy action π(s) and the critic's gradient at the predicted next
state ŝ'. That is what ``value_gradient_at="next"`` (default) does; ``"current"`` evaluates
∂V/∂s at s, as (6-19) prints it. The write is ``lrsel.llr.SampleMemory.move_outputs``, the
primitive the LLR critic uses.

Deviations, stated:

* ``actor_gradient="value"`` (default) is (6-19) as printed, ∂V/∂s β_a. Grondman's code
  ascends ∂r/∂a + γ ∂V/∂s β_a with the action penalty −2Pa of the quadratic reward
  (``"reward_value"``); the thesis' MLAC does not use the reward function (6-9: reward
  access is what sets VGBP apart), so the printed form is the default.
* Grondman's code also zeroes β_a when π(s) is within 8 % of an action bound; here the
  stored actions are clipped to the box instead (a gradient pushing outward then leaves
  them at the bound and one pointing inward can still pull them back).
* The critic stores no state closer than ``critic_merge_radius`` to a stored one, exactly as
  in ``vgbp-llr`` (see ``lrsel.critics.llr_critic``), so that the two share their critic.

``predictor=model`` acts on the model's d-step prediction (``lrsel.predictor``); the actor
then also learns at the measured s with the action the plant applied during the step.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from lrsel.agents.acting import PredictedNoisyActing
from lrsel.agents.base import Agent
from lrsel.agents.groups import (
    exploration_params,
    llr_bytes,
    llr_params,
    make_process_model,
    model_params,
    predictor_params,
)
from lrsel.agents.params import Choice, Float
from lrsel.agents.registry import register
from lrsel.arrays import clip
from lrsel.critics import LlrCritic
from lrsel.llr import LocalLinearModel
from lrsel.rewards import angle_periods, wrap_angles_at

__all__ = ["Mlac"]


@register("mlac", tags=("actor-critic", "model-learning", "ch6"))
class Mlac(PredictedNoisyActing, Agent):
    """MLAC: LLR actor, LLR critic and LLR process model, actor ascent through the model."""

    params = {
        **exploration_params(every=3),
        **model_params(),
        **llr_params("critic_", capacity=2000, k=20),
        "alpha": Float(0.1, "critic learning rate α_c", 0.0, above=True),
        "lam": Float(0.65, "critic eligibility trace decay λ", 0.0, 1.0),
        "critic_merge_radius": Float(
            0.02, "a state this close (scaled units) to a stored one is not stored again", 0.0
        ),
        **llr_params("actor_", capacity=2000, k=9),
        "actor_alpha": Float(0.04, "actor learning rate α_a (Table 6-2)", 0.0, above=True),
        "actor_replacement": Choice(
            "oldest", "actor memory replacement rule", ("oldest", "redundancy")
        ),
        "actor_gradient": Choice(
            "value", "value: ∂V/∂s β_a (eq. 6-19); reward_value: −2Pa + γ ∂V/∂s β_a (Grondman)",
            ("value", "reward_value"),
        ),
        "value_gradient_at": Choice(
            "next", "where ∂V/∂s is taken: the predicted next state or the current one",
            ("next", "current"),
        ),
        **predictor_params(),
    }  # fmt: skip

    _policy_near: np.ndarray | None = None  # (agents saved before it)

    def __init__(self, task, params: dict[str, Any], rng: np.random.Generator) -> None:
        super().__init__(task, params, rng)
        p = self.p
        self.gamma = task.discount
        self.low, self.high = task.action_low, task.action_high
        self.P = np.asarray(task.reward_P, dtype=float)
        periods = angle_periods(task.periodic)
        self.model = make_process_model(task, p)
        self.critic = LlrCritic(
            task.state_dim, capacity=p["critic_capacity"], k=p["critic_k"],
            scaling=p["critic_scaling"], alpha=p["alpha"], gamma=self.gamma, lam=p["lam"],
            merge_radius=p["critic_merge_radius"], periods=periods,
        )  # fmt: skip
        self.actor = LocalLinearModel(
            task.state_dim, task.action_dim, p["actor_capacity"], p["actor_k"],
            scaling=p["actor_scaling"], replacement=p["actor_replacement"], periods=periods,
            empty_output=0.5 * (self.low + self.high),
        )  # fmt: skip
        self.actor_updates = 0
        """Cumulative number of actor updates (one per learning step)."""
        self._policy_state = self._policy_action = self._policy_near = None
        self.init_acting()

    @classmethod
    def memory_bytes(cls, task, params) -> dict[str, float]:
        n, m = task.state_dim, task.action_dim
        return {"critic_capacity": llr_bytes(params["critic_capacity"], n),
                "actor_capacity": llr_bytes(params["actor_capacity"], n + m),
                "model_capacity": llr_bytes(params["model_capacity"], n + m)}  # fmt: skip

    # -- acting -----------------------------------------------------------------------
    def _policy(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(π(s), the actor's neighbours of s): the actor's local fit at s, clipped to the
        action box (no side effects)."""
        fit = self.actor.query(s)
        return clip(fit.y, self.low, self.high), fit.indices

    def greedy_action(self, s: np.ndarray) -> np.ndarray:
        return self._policy(s)[0]

    def act(self, s: np.ndarray) -> np.ndarray:
        s = self.perceived(s)
        a, near = self._policy(s)
        self._policy_state, self._policy_action, self._policy_near = s, a, near
        return self.sent(a)

    # -- learning ---------------------------------------------------------------------
    def observe(self, s, a, r, s_next, terminal) -> None:
        if self.greedy:
            return
        a = clip(self.applied(a), self.low, self.high)
        if self._policy_state is s:  # the actor has not changed since act
            u, near = self._policy_action, self._policy_near
        else:
            u, near = self._policy(s)
        beta_s, beta_a, beta_b, fit = self.model.local(s, u)
        if self.p["value_gradient_at"] == "next":
            s_pred = wrap_angles_at(beta_s @ s + beta_a @ u + beta_b, self.model.wrapped_indices)
            dV = self.critic.gradient(s_pred)
        else:
            dV = self.critic.gradient(s)
        g = dV @ beta_a  # ∂V/∂s · ∂P̂/∂a  (eq. 6-19), shape (m,)
        if self.p["actor_gradient"] == "reward_value":
            g = self.gamma * g - 2.0 * self.P * u
        self._update_actor(s, a, self.p["actor_alpha"] * g, near)
        self.critic.observe(s, r, s_next, terminal)
        self.model.add(s, a, s_next, fit)

    def _update_actor(
        self, s: np.ndarray, a: np.ndarray, increment: np.ndarray, near: np.ndarray
    ) -> None:
        """Insert (s, a), then move the K_a neighbours ``near`` of s (from the policy's fit,
        before insertion) and the new sample by ``increment``, clipped to the action box
        (eq. 6-18)."""
        mem = self.actor.memory
        slot = self.actor.add(s, a)
        # near holds distinct slots; each row moves independently, so no sorting is needed
        idx = near if slot in near else np.append(near, slot)
        mem.move_outputs(increment, idx, bounds=(self.low, self.high))
        self.actor_updates += 1

    def end_trial(self) -> None:
        if not self.greedy:
            self.critic.end_trial()

    # -- what a viewer shows ----------------------------------------------------------
    def value_map(self, axes: Sequence[np.ndarray | float]) -> np.ndarray:
        return self.critic.value_on_grid(axes)

    def stored_samples(self) -> dict[str, np.ndarray]:
        mem = self.actor.memory
        return {
            "critic": self.critic.stored_states(),
            "actor": mem.X[: mem.size].copy(),
            "process model": self.model.stored_states(),
        }
