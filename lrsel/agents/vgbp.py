"""Value-Gradient Based Policy (thesis chapter 6, Algorithm 6.1).

A critic-only agent: it learns V (the critic) and a process model (LLR), knows the reward
function, and acts by maximising R + γV over the next step (section 6-6):

    per step, after measuring s' and r:
        critic update with (s, r, s')                      (Alg. 6.1 lines 5-8)
        insert [s a | s'] in the process-model memory      (line 10)
        (β_s, β_a, β_b) ← LLR fit at s'                    (line 12)
        a_c ← solve −∂R/∂a = γ ∂V/∂s(s') β_a               (line 13, eq. 6-39)
        a ← clip(clip(a_c) + ε), ε ~ N(0, σ²)              (lines 14-15)

Three critics, one agent each: ``vgbp-lstd`` (RBF LSTD(λ), solved every ``solve_every``
trials), ``vgbp-llr`` (LLR critic) and ``vgbp-td`` (RBF TD(λ) with a learning rate).

Choices the thesis leaves open, documented here:
* the LLR fit needs an action as part of its query input ("obtain β^P from M^P for
  s_{k+1}" names only the state); we query at the centre of the action box, so the greedy
  policy is a function of the state alone (the pendulum and the arm are control-affine, so
  β_a hardly depends on the query action);
* ``explore_every`` = k adds the noise on every k-th step of a trial only (Table 6-2's
  "once every three time steps"); the other steps apply the clipped greedy action.

``predictor=model`` (``lrsel.predictor``; default off) acts on the state the learned model
predicts ``predictor_steps`` = d steps ahead (default: the run variant's declared delay)
from the measurement and the d actions already sent, as the thesis' agent did on its
setup (6-7-1); the model then learns each transition from the action the plant applied
during it, which with a delay is the one sent d steps before. Off, nothing changes.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from lrsel.agents.acting import PredictedNoisyActing
from lrsel.agents.auto import AUTO_Q_PARAMS, make_auto_prior
from lrsel.agents.base import Agent
from lrsel.agents.groups import (
    exploration_params,
    llr_bytes,
    llr_params,
    make_process_model,
    make_rbf,
    model_params,
    predictor_params,
    rbf_features,
    rbf_params,
)
from lrsel.agents.params import Choice, Float, Int
from lrsel.agents.registry import register
from lrsel.agents.value_gradient import (
    clipped_first_order_action,
    first_order_action,
    next_state_action,
)
from lrsel.arrays import clip
from lrsel.critics import LlrCritic, LstdCritic, TdCritic
from lrsel.rewards import QuadraticReward, angle_periods

COMMON_PARAMS = {
    **exploration_params(),
    "action_form": Choice(
        "first_order",
        "first_order (eq. 6-39) or next_state (argmax R + γV(ŝ'))",
        ("first_order", "next_state"),
    ),  # fmt: skip
    **model_params(),
    **predictor_params(),
}


class VgbpAgent(PredictedNoisyActing, Agent):
    """VGBP with a critic chosen by the subclass (see the module docstring)."""

    def __init__(self, task, params: dict[str, Any], rng: np.random.Generator) -> None:
        super().__init__(task, params, rng)
        if not (task.reward_P > 0).all():
            raise ValueError("VGBP's action rule (eq. 6-39) needs every action penalty P > 0")
        self.gamma = task.discount
        self.reward = QuadraticReward.from_spec(task)
        self.low, self.high = task.action_low, task.action_high
        self.model = make_process_model(task, self.p)
        self.critic = self.make_critic()
        self._query_action = 0.5 * (self.low + self.high)
        # the model fit of the state last acted in; the redundancy rule of the model's memory
        # scores the transition from that state with it instead of searching again
        self._fit_state = self._fit = None
        self.init_acting()

    def make_critic(self):
        raise NotImplementedError

    # -- acting -----------------------------------------------------------------------
    def _greedy(self, s: np.ndarray):
        """(clipped maximiser of R + γV over the next step, the model fit at s)."""
        beta_s, beta_a, beta_b, fit = self.model.local(s, self._query_action)
        dV = self.critic.gradient(s)  # ∂V/∂s (eq. 6-31; β_s^C for the LLR critic)
        if self.p["action_form"] != "next_state":
            a = clipped_first_order_action(
                dV, beta_a, self.reward.P, self.gamma, self.low, self.high
            )
            return a, fit
        a = first_order_action(dV, beta_a, self.reward.P, self.gamma)
        a = next_state_action(
            s, beta_s, beta_a, beta_b, self.critic, self.reward, self.gamma,
            self.low, self.high, start=a,
        )  # fmt: skip
        return clip(a, self.low, self.high), fit

    def greedy_action(self, s: np.ndarray) -> np.ndarray:
        return self._greedy(s)[0]

    def act(self, s: np.ndarray) -> np.ndarray:
        s = self.perceived(s)
        a, self._fit = self._greedy(s)
        self._fit_state = s
        return self.sent(a)

    # -- learning ---------------------------------------------------------------------
    def observe(self, s, a, r, s_next, terminal) -> None:
        if self.greedy:
            return
        self.critic.observe(s, r, s_next, terminal)
        self.model.add(s, self.applied(a), s_next, self._fit if self._fit_state is s else None)

    def end_trial(self) -> None:
        if not self.greedy:
            self.critic.end_trial()

    # -- what a viewer shows ----------------------------------------------------------
    def value_map(self, axes: Sequence[np.ndarray | float]) -> np.ndarray:
        return self.critic.value_on_grid(axes)

    def stored_samples(self) -> dict[str, np.ndarray]:
        return {"process model": self.model.stored_states()}


class RbfVgbp(VgbpAgent):
    """VGBP on an RBF critic (shared by the LSTD and TD versions)."""

    fast_value_map = True

    def state_domain(self) -> tuple[np.ndarray, np.ndarray]:
        grid = self.critic.features.grid
        return grid.low.copy(), grid.high.copy()


@register("vgbp-lstd", tags=("critic-only", "model-learning", "ch6", "ch7"))
class VgbpLstd(RbfVgbp):
    """VGBP, RBF LSTD(lambda) critic solved every solve_every trials (ch. 6, Table 6-4)."""

    params = {
        **COMMON_PARAMS,
        **rbf_params(),
        "lam": Float(0.3, "eligibility trace decay λ", 0.0, 1.0),
        "q": Float(0.5, "A0 = q I, the LSTD initialisation (section 7-1-1); auto: start at "
                   "q_auto_start, x10 when the critic overfits (F3)", 0.0, above=True,
                   auto=True),
        "solve_every": Int(1, "solve the critic every n trials", minimum=1),
        **AUTO_Q_PARAMS,
    }  # fmt: skip

    @classmethod
    def memory_bytes(cls, task, params) -> dict[str, float]:
        n = rbf_features(params)
        return {"rbf_count": 8.0 * n * (2 * n + 256 * 2 + task.state_dim + 4),
                "model_capacity": llr_bytes(params["model_capacity"],
                                            task.state_dim + task.action_dim)}  # fmt: skip

    def make_critic(self):
        p = self.p
        self.auto_q = make_auto_prior(self.task, p) if p["q"] == "auto" else None
        q = self.auto_q.q if self.auto_q is not None else p["q"]
        return LstdCritic(
            make_rbf(p), gamma=self.gamma, lam=p["lam"], q=q, b0=0.0, mode="batched",
            block_trials=p["solve_every"], cond_warn=None, cache_jacobian=True,
        )  # fmt: skip

    def observe(self, s, a, r, s_next, terminal) -> None:
        super().observe(s, a, r, s_next, terminal)
        if self.auto_q is not None and not self.greedy:
            self.auto_q.observe_reward(r)

    def end_trial(self) -> None:
        super().end_trial()
        if self.auto_q is not None and not self.greedy:
            if self.critic.trials % self.critic.block_trials == 0:  # θ was just solved
                self.auto_q.check(self.critic)


@register("vgbp-td", tags=("critic-only", "model-learning", "ch6"))
class VgbpTd(RbfVgbp):
    """VGBP, RBF TD(lambda) critic with learning rate alpha (the thesis' VGBP_td)."""

    params = {
        **COMMON_PARAMS,
        **rbf_params(),
        "lam": Float(0.65, "eligibility trace decay λ", 0.0, 1.0),
        "alpha": Float(0.2, "critic learning rate α", 0.0, above=True),
    }

    @classmethod
    def memory_bytes(cls, task, params) -> dict[str, float]:
        n = rbf_features(params)
        return {"rbf_count": 8.0 * n * (task.state_dim + 6),
                "model_capacity": llr_bytes(params["model_capacity"],
                                            task.state_dim + task.action_dim)}  # fmt: skip

    def make_critic(self):
        p = self.p
        return TdCritic(
            make_rbf(p), alpha=p["alpha"], gamma=self.gamma, lam=p["lam"], cache_jacobian=True
        )


@register("vgbp-llr", tags=("critic-only", "model-learning", "ch6"))
class VgbpLlr(VgbpAgent):
    """VGBP, LLR critic and LLR process model (Table 6-2)."""

    params = {
        **exploration_params(every=3),
        **{k: v for k, v in COMMON_PARAMS.items() if k not in exploration_params()},
        **llr_params("critic_", capacity=2000, k=20),
        "alpha": Float(0.1, "critic learning rate α", 0.0, above=True),
        "lam": Float(0.65, "eligibility trace decay λ", 0.0, 1.0),
        # Not in the thesis: without merging, repeated visits of the fixed start state fill
        # the K neighbours with copies and the critic's slope there vanishes (llr_critic.py).
        "critic_merge_radius": Float(
            0.02, "a state this close (scaled units) to a stored one is not stored again", 0.0
        ),
    }

    @classmethod
    def memory_bytes(cls, task, params) -> dict[str, float]:
        return {"critic_capacity": llr_bytes(params["critic_capacity"], task.state_dim),
                "model_capacity": llr_bytes(params["model_capacity"],
                                            task.state_dim + task.action_dim)}  # fmt: skip

    def make_critic(self):
        p = self.p
        return LlrCritic(
            self.task.state_dim, capacity=p["critic_capacity"], k=p["critic_k"],
            scaling=p["critic_scaling"], alpha=p["alpha"], gamma=self.gamma, lam=p["lam"],
            merge_radius=p["critic_merge_radius"], periods=angle_periods(self.task.periodic),
        )  # fmt: skip

    def stored_samples(self) -> dict[str, np.ndarray]:
        return {**super().stored_samples(), "critic": self.critic.stored_states()}
