"""Policy-gradient actor-critics on a linear Gaussian policy (thesis chapters 2, 4 and 8).

All share one normalised RBF grid φ for actor and critic ("Actor and critic share the same
set of basis functions", 4-2-2), the Gaussian policy a ~ 𝒩(ϑᵀφ(s), σ²) of
:class:`lrsel.policies.GaussianPolicy` (unclipped samples, the environment clips) and
ϑ₀ = 0 (``policy_init=uniform`` draws ϑ₀ ~ U(action box) per entry, our reading of 8-1's
"random initializations").

* ``sac``: standard actor-critic (2-42, 2-43, read as ϑ ← ϑ + α_a δ (a − μ) φ(s)). The
  critic is TD(λ) on V (λ = 0 is eq 2-42), or per-step LSTD(λ) with ``critic=lstd``
  (the toolbox's actorcriticLSTDLambda; δ is then computed with the LSTD θ). Every step
  is an actor update.
* ``vac-lstd``: Algorithm 4.1. LSTD-Q(λ) on [φ; ψ] (θ, w = A⁻¹b after every step, from LU
  factors of A and Woodbury terms: ``LstdQCritic(mode="factored")``); when the
  angle between the two newest natural gradients w is ≤ ε_angle, ϑ ← ϑ + α_a F w with
  F = Φ/N (4-5 … 4-9), then A ← η_c A + (1 − η_c) A₀, b ← η_c b, e ← η_c e (4-10) and
  Φ, N ← η_F Φ, η_F N.
* ``nac-lstd``: the same critic and test, ϑ ← ϑ + α_a w/‖w‖ (4-17, ``normalise=true``) or
  α_a w (Algorithm 2.1 line 12, ``normalise=false``), with the forgetting of 4-16.
* ``vac-td``, ``nac-td``: TD(λ) on [φ; ψ] (:class:`lrsel.critics.TdQCritic`, eq 4-18) in
  place of LSTD-Q, the same angle test and actor steps (Table 4-4).

Actor steps (``lrsel.steps``, chapter 3 and 5-1-3): ``actor_step=fixed`` (default) is the
thesis' rule of each agent above; ``normalised`` is α_a g/‖g‖ on the agent's ascent
direction g (F w for VAC, w for NAC, δ (a − μ) φ for SAC; for NAC the same as
``normalise=true``); ``lm`` (Levenberg–Marquardt in ascent form, with ``lm_*``) and ``eig``
(g/|λ_absmax(H)|, no learning rate) take a policy Hessian from ``hessian=`` (our online
feeding of chapter 5's estimators: ``OnlineHessian``). LM's damping needs the actual
improvement of a step, which RL does not observe: we feed the change of the trial return
from the previous trial to the one in which the actor was updated (our choice; the thesis
ran LM on known functions only), and with ``lm_retract=true`` a step that made it worse is
undone at the end of the trial.

Options: ``actor_updates=false`` estimates the gradient at the fixed initial policy (the
toolbox's NonUpdateVAC; the angle test still runs and nothing is forgotten);
``record_gradients=true`` keeps every gradient estimate at which the angle test passed and
each trial's final one (``agent.gradients``, a :class:`lrsel.actors.GradientLog`); with
``lrsel run --save-agents`` it is in every ``rep-RRR.agent`` file, and
:func:`gradient_arrays` reads it back. (NAC keeps a Fisher estimate, without forgetting,
η_F = 1, only then, so that its log has F·w too; without the log its F is not accumulated.)
``actor_updates`` (the attribute) counts the actor updates made so far.

Choices the thesis leaves open, documented here:
* the angle test compares w_{k+1} with w_k (the printed ∠(w_k, w_{k−1}) would test the
  estimate before the one used); after an update the re-solved w is the next reference;
* a zero w (the first step) fails the test; no minimum number of steps between updates;
* η_c of the TD versions forgets w and its trace only (``TdQCritic.forget``);
* NAC's A₀ and ε_angle are VAC's (10⁻³ I, 1°);
* ``q_w`` (ours; default: q, the thesis' A₀ = qI) gives LSTD-Q's w block its own prior
  q_w I (:class:`lrsel.critics.LstdQCritic`). The natural gradient w = F⁻¹∇J is large along
  the directions of F the trajectories hardly excite; with one A₀ = 10⁻³ I on the arm (4-D,
  81 RBFs, ψ ∝ 1/σ = 20/N m) a normalised NAC step of length α_a moves μ on the visited
  states by only ~0.002 α_a RMS (0.02 α_a on the pendulum), the rest is a random walk of the
  other weights; q_w = 100 raises it to ~0.08 α_a (docs/results/actor-critic-arm.md). VAC's
  F w cancels those directions (the thesis' 4-14, 4-15) and needs no damping;
* SAC's parameters are not in the thesis. Ours on the pendulum (α_a = 0.005, α_c = 0.2,
  λ = 0.95) come from 10 one-seed runs of 40–60 trials: with TD-VAC's α_a = 0.05 the policy
  improves for ~10 trials and then drifts away (the step α δ ε φ is a random walk where the
  mean saturates, with a size set by |δ|, which the slow TD critic keeps large);
* with several action components the Fisher estimate is block-diagonal, one block per
  component (``lrsel.actors.FisherEstimate``);
* eligibility traces are reset at the start of every trial, all else persists (the thesis'
  algorithm boxes are continuing, its experiments episodic).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lrsel.actors import AngleTest, FisherEstimate, GradientLog, actor_step
from lrsel.agents.base import Agent
from lrsel.agents.groups import make_rbf, rbf_features, rbf_params
from lrsel.agents.params import Bool, Choice, Float
from lrsel.agents.registry import register
from lrsel.agents.second_order import (
    OnlineHessian,
    actor_step_params,
    hessian_params,
    make_actor_step,
)
from lrsel.arrays import clip, same_state
from lrsel.checks import as_vector
from lrsel.critics import LstdCritic, LstdQCritic, TdCritic, TdQCritic
from lrsel.critics.overfit import feasible_value_range
from lrsel.features.base import Features
from lrsel.policies import GaussianPolicy

__all__ = ["NacLstd", "NacTd", "Sac", "VacLstd", "VacTd", "gradient_arrays"]

ACTOR_PARAMS = {
    "sigma": Float(..., "exploration std σ of the Gaussian policy", minimum=0.0, above=True,
                   shared="sigma", unit="action units"),
    **rbf_params(),
    "alpha_a": Float(0.3, "actor learning rate α_a", 0.0),
    "lam": Float(0.6, "eligibility trace decay λ", 0.0, 1.0),
    "policy_init": Choice("zero", "ϑ₀: zero, or uniform (each entry ~ U(action box))",
                          ("zero", "uniform")),
    "actor_updates": Bool(True, "update the actor (false: estimate gradients at ϑ₀ only)"),
    **actor_step_params(),
    **hessian_params(),
}  # fmt: skip

GRADIENT_PARAMS = {
    "eta_c": Float(0.99, "critic forgetting factor η_c after each actor update", 0.0, 1.0),
    "angle_eps_deg": Float(1.0, "actor update when consecutive w are within ε_angle", 0.0,
                           unit="degrees"),
    "record_gradients": Bool(False, "keep every tested gradient estimate (agent.gradients)"),
}  # fmt: skip

LSTDQ_PARAMS = {
    "q": Float(1e-3, "A0 = q I, the LSTD-Q initialisation", 0.0, above=True),
    "q_w": Float(0.0, "ours: A0's w block q_w I, a damping of the natural gradient (0: q, "
                 "the thesis' A0 = q I)", 0.0, neutral=True),
}  # fmt: skip
TDQ_PARAMS = {"alpha_c": Float(0.1, "critic learning rate α_c", 0.0, above=True)}
VANILLA_PARAMS = {"eta_F": Float(0.9, "Fisher-matrix forgetting factor η_F", 0.0, 1.0)}
NATURAL_PARAMS = {"normalise": Bool(True, "step on w/‖w‖ (eq 4-17) instead of w")}


class GaussianActorCritic(Agent):
    """Common part: features, Gaussian policy, acting and the viewer methods."""

    fast_value_map = True
    actor_updates = 0

    def __init__(
        self,
        task,
        params: dict[str, Any],
        rng: np.random.Generator,
        features: Features | None = None,
        critic_features: Features | None = None,
    ) -> None:
        """``features`` (actor φ_a) and ``critic_features`` (φ_c) replace the RBF grid of
        the parameters (default: one grid for both, as the thesis); tests use them to run
        the agent on systems with known optima."""
        super().__init__(task, params, rng)
        p = self.p
        self.features = make_rbf(p) if features is None else features
        self.critic_features = self.features if critic_features is None else critic_features
        m, n = task.action_dim, self.features.n_features
        theta0 = 0.0
        if p["policy_init"] == "uniform":
            lo, hi = np.repeat(task.action_low, n), np.repeat(task.action_high, n)
            theta0 = rng.uniform(lo, hi)
        self.policy = GaussianPolicy(self.features, m, p["sigma"], theta0)
        self.low, self.high = task.action_low, task.action_high
        self.critic = self.make_critic()
        self.actor_updates = 0
        self.trial = self.step = self.total_steps = 0
        # the step rule when not the thesis' own (actor_step=fixed), and its Hessian
        self.step_rule = None if p["actor_step"] == "fixed" else make_actor_step(p)
        self.hessian = None
        if self.step_rule is not None and self.step_rule.needs_hessian:
            v_min, _ = feasible_value_range(
                task, np.asarray(p["rbf_low"]), np.asarray(p["rbf_high"])
            )
            self.hessian = OnlineHessian(p, self.policy, task.discount, v_min)
        self._trial_return, self._previous_return = 0.0, None
        self._stepped_in_trial, self._theta_before_step = False, None
        self._s = np.full(task.state_dim, np.nan)
        self._phi = np.zeros(n)
        self._mu = np.zeros(m)

    def make_critic(self):
        raise NotImplementedError

    @classmethod
    def memory_bytes(cls, task, params) -> dict[str, float]:
        n = rbf_features(params) * (1 + task.action_dim)
        return {"rbf_count": 8.0 * n * (3 * n + 512)}

    # -- acting -----------------------------------------------------------------------
    def greedy_action(self, s: np.ndarray) -> np.ndarray:
        return np.clip(self.policy.mean(s), self.low, self.high)

    def begin_trial(self, s0: np.ndarray) -> None:
        self.step = 0
        self._trial_return = 0.0
        if self.hessian is not None:
            self.hessian.begin_trial()

    def actor_parameters(self) -> np.ndarray:
        return self.policy.params

    # -- actor steps other than the thesis' own (actor_step != fixed) ------------------
    def _observe_for_step_rule(self, s, phi, psi, r) -> None:
        """Per step: the trial return for LM's feedback and a per-step Hessian's inputs."""
        self._trial_return += r
        if self.hessian is not None and self.hessian.per_step:
            self.hessian.observe_step(phi, psi, r, self.critic.value(s))

    def _rule_step(self, g: np.ndarray) -> np.ndarray:
        """Δϑ of the step rule for the ascent direction g (flat, as ϑ)."""
        H = None
        if self.hessian is not None:
            self.hessian.observe_update(self.policy.params, g)
            H = self.hessian.hessian()
        self._theta_before_step = self.policy.params.copy()
        self._stepped_in_trial = True
        return self.step_rule.step(g, H)

    def _after_rule_step(self) -> None:
        if self.hessian is not None:
            self.hessian.after_update()

    def _step_rule_feedback(self) -> None:
        """End of a trial: LM's damping from the change of the trial return (docstring)."""
        if self.step_rule is None:
            return
        if self._stepped_in_trial and self._previous_return is not None:
            if not self.step_rule.feedback(self._trial_return - self._previous_return):
                self.policy.params = self._theta_before_step  # lm_retract: undo the step
        self._previous_return = self._trial_return
        self._stepped_in_trial = False

    def act(self, s: np.ndarray) -> np.ndarray:
        s = as_vector(s, self.policy.dim, "s")
        phi = self._phi_of(s)
        mu = self.policy.mean_from(phi)
        self._s[:], self._phi, self._mu = s, phi, mu
        self.last_greedy_action = clip(mu, self.low, self.high)
        if self.greedy:
            return self.last_greedy_action
        return self.policy.sample_around(mu, self.rng)

    def _phi_of(self, s: np.ndarray) -> np.ndarray:
        """φ(s) of a validated state. The critic evaluated φ(s') of the last transition and
        keeps it (``LinearValue``'s one-state cache); when actor and critic share the grid
        (the default) and s is that s', it is reused: one RBF evaluation per step instead of
        two, with the same numbers (the same function of the same state)."""
        critic = self.critic
        phi = critic.cached_features(s) if critic.features is self.features else None
        return self.features._phi(s.reshape(1, -1))[0] if phi is None else phi

    def _features_at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """φ(s) and μ(s) as ``act`` computed them (again if s is not the last acted state)."""
        s = np.asarray(s, dtype=float)
        if not same_state(self._s, s):
            phi = self.policy.phi(s)
            return phi, self.policy.mean_from(phi)
        return self._phi, self._mu

    def end_trial(self) -> None:
        if not self.greedy:
            self._step_rule_feedback()
            self.critic.end_trial()
            self.trial += 1

    # -- what a viewer shows ----------------------------------------------------------
    def value_map(self, axes: Sequence[np.ndarray | float]) -> np.ndarray:
        """V(s) = θᵀφ(s); for the Q-critics this is Q at the policy mean (ψ = 0 there)."""
        return self.critic.value_on_grid(axes)

    def policy_map(self, axes: Sequence[np.ndarray | float]) -> np.ndarray:
        """The policy mean μ(s), unclipped (where it leaves the action box, Fig. 4-4)."""
        return self.policy.mean_on_grid(axes)

    def state_domain(self) -> tuple[np.ndarray, np.ndarray]:
        grid = getattr(self.critic_features, "grid", None)
        return None if grid is None else (grid.low.copy(), grid.high.copy())


@register("sac", tags=("actor-critic", "ch2", "ch4"))
class Sac(GaussianActorCritic):
    """Standard actor-critic: Gaussian policy, TD(lambda) or LSTD(lambda) V-critic (2-42, 2-43)."""

    params = {
        **ACTOR_PARAMS,
        "alpha_a": Float(0.005, "actor learning rate α_a", 0.0),
        "lam": Float(0.95, "eligibility trace decay λ", 0.0, 1.0),
        "critic": Choice("td", "V-critic: td (TD(λ), eq 2-42) or lstd (per-step LSTD(λ))",
                         ("td", "lstd")),
        "alpha_c": Float(0.2, "critic learning rate α_c (critic=td)", 0.0, above=True),
        "q": Float(1e-3, "A0 = q I (critic=lstd)", 0.0, above=True),
    }  # fmt: skip

    def make_critic(self):
        p, gamma = self.p, self.task.discount
        if p["critic"] == "lstd":
            return LstdCritic(self.critic_features, gamma, p["lam"], p["q"], cond_warn=None)
        return TdCritic(self.critic_features, p["alpha_c"], gamma, p["lam"])

    def observe(self, s, a, r, s_next, terminal) -> None:
        if self.greedy:
            return
        phi, mu = self._features_at(s)
        a = np.asarray(a, dtype=float)
        if self.step_rule is not None:
            self._observe_for_step_rule(s, phi, self.policy.score_from(phi, a, mu), r)
        delta = self.critic.observe(s, r, s_next, terminal)  # δ before the critic update
        self.step += 1
        self.total_steps += 1
        if not self.p["actor_updates"]:
            return
        if self.step_rule is None:
            # ϑ_j ← ϑ_j + α_a δ (a_j − μ_j) φ(s)   (2-43, read as in the module docstring)
            self.policy.add_outer((self.p["alpha_a"] * delta) * (a - mu), phi)
        else:
            self.policy.params += self._rule_step(np.outer(delta * (a - mu), phi).reshape(-1))
            self._after_rule_step()
        self.actor_updates += 1


class PolicyGradientActorCritic(GaussianActorCritic):
    """VAC/NAC: a Q-critic on [φ; ψ] whose w is tested, then stepped on (module docstring)."""

    step_kind = "vanilla"
    _fisher_used = True  # (agents saved before this attribute existed accumulate F)

    def __init__(self, task, params: dict[str, Any], rng: np.random.Generator, **blocks) -> None:
        super().__init__(task, params, rng, **blocks)
        n_w = self.policy.n_params
        self.angle = AngleTest(self.p["angle_eps_deg"], n_w)
        eta_F = self.p.get("eta_F", 1.0)
        self.fisher = FisherEstimate(self.features.n_features, self.policy.sigma, eta_F)
        self.gradients = GradientLog() if self.p["record_gradients"] else None
        if self.step_kind == "natural" and self.p["normalise"]:
            self.step_kind = "normalised"
        # F·w is the step of VAC; NAC needs it only for the gradient log (module docstring)
        self._fisher_used = self.step_kind == "vanilla" or self.gradients is not None

    def observe(self, s, a, r, s_next, terminal) -> None:
        if self.greedy:
            return
        phi, mu = self._features_at(s)
        psi = self.policy.score_from(phi, np.asarray(a, dtype=float), mu)
        if self.step_rule is not None:
            self._observe_for_step_rule(s, phi, psi, r)
        if self._fisher_used:
            self.fisher.add(phi)  # Alg. 4.1 line 4
        self.critic.observe(s, r, s_next, terminal, psi=psi)  # lines 6-10
        self.step += 1
        self.total_steps += 1
        w = self.critic.w
        if not self.angle.passed(w):  # line 12
            return
        Fw = self.fisher.vanilla(w) if self._fisher_used else None
        update = self.p["actor_updates"]
        if self.gradients is not None:
            self.gradients.add(self.trial, self.step, self.total_steps, int(update), w, Fw)
        if update:
            if self.step_rule is None:
                self.policy.add_to_params(actor_step(self.step_kind, self.p["alpha_a"], w, Fw))
            else:
                self.policy.params += self._rule_step(w if self.step_kind != "vanilla" else Fw)
                self._after_rule_step()
            self.forget()
            if self._fisher_used:
                self.fisher.forget()  # line 16
            self.angle.restart(self.critic.w)
            self.actor_updates += 1

    def forget(self) -> None:
        self.critic.forget(self.p["eta_c"], restore_prior=True)  # line 15, eq 4-10

    def end_trial(self) -> None:
        if not self.greedy and self.gradients is not None:
            w = self.critic.w
            self.gradients.add(self.trial, self.step, self.total_steps, -1, w,
                               self.fisher.vanilla(w))  # fmt: skip
        super().end_trial()


class LstdQActorCritic(PolicyGradientActorCritic):
    def make_critic(self):
        p = self.p
        return LstdQCritic(
            self.critic_features, self.policy.n_params, self.task.discount, p["lam"], p["q"],
            q_w=p["q_w"] or None, mode="factored", cond_warn=None,
        )  # fmt: skip


class TdQActorCritic(PolicyGradientActorCritic):
    def make_critic(self):
        p = self.p
        return TdQCritic(
            self.critic_features, self.policy.n_params, p["alpha_c"], self.task.discount, p["lam"]
        )

    def forget(self) -> None:
        self.critic.forget(self.p["eta_c"])


@register("vac-lstd", tags=("actor-critic", "ch4", "ch8"))
class VacLstd(LstdQActorCritic):
    """Vanilla actor-critic: LSTD-Q(lambda), vanilla step F w (Algorithm 4.1, Table 4-4)."""

    params = {**ACTOR_PARAMS, **GRADIENT_PARAMS, **LSTDQ_PARAMS, **VANILLA_PARAMS}
    step_kind = "vanilla"


@register("nac-lstd", tags=("actor-critic", "ch4"))
class NacLstd(LstdQActorCritic):
    """Natural actor-critic: LSTD-Q(lambda), step on w or w/|w| (Alg. 2.1, 4-16, 4-17)."""

    params = {
        **ACTOR_PARAMS, **GRADIENT_PARAMS, **LSTDQ_PARAMS, **NATURAL_PARAMS,
        "lam": Float(0.85, "eligibility trace decay λ", 0.0, 1.0),
        "eta_c": Float(0.95, "critic forgetting factor η_c after each actor update", 0.0, 1.0),
    }  # fmt: skip
    step_kind = "natural"


@register("vac-td", tags=("actor-critic", "ch4"))
class VacTd(TdQActorCritic):
    """TD-VAC: TD(lambda) critic on [phi; psi] (eq 4-18), vanilla step F w (Table 4-4)."""

    params = {
        **ACTOR_PARAMS, **GRADIENT_PARAMS, **TDQ_PARAMS, **VANILLA_PARAMS,
        "alpha_a": Float(0.05, "actor learning rate α_a", 0.0),
        "lam": Float(0.85, "eligibility trace decay λ", 0.0, 1.0),
        "eta_c": Float(1.0, "forgetting factor η_c of w after each actor update", 0.0, 1.0),
    }  # fmt: skip
    step_kind = "vanilla"


@register("nac-td", tags=("actor-critic", "ch4"))
class NacTd(TdQActorCritic):
    """TD-NAC: TD(lambda) critic on [phi; psi] (eq 4-18), step on w or w/|w| (Table 4-4)."""

    params = {
        **ACTOR_PARAMS, **GRADIENT_PARAMS, **NATURAL_PARAMS,
        "alpha_c": Float(0.4, "critic learning rate α_c", 0.0, above=True),
        "alpha_a": Float(0.05, "actor learning rate α_a", 0.0),
        "lam": Float(0.85, "eligibility trace decay λ", 0.0, 1.0),
        "eta_c": Float(0.0, "forgetting factor η_c of w after each actor update", 0.0, 1.0),
        "normalise": Bool(False, "step on w/‖w‖ (eq 4-17) instead of w"),
    }  # fmt: skip
    step_kind = "natural"


def gradient_arrays(agent_file: Path) -> dict[str, np.ndarray]:
    """The gradient log (``record_gradients=true``) of an agent saved by
    ``lrsel run --save-agents``: see :meth:`lrsel.actors.GradientLog.arrays`."""
    agent = Agent.load(Path(agent_file))
    log = getattr(agent, "gradients", None)
    if log is None:
        from lrsel.errors import UserError

        raise UserError(f"{agent_file}: the agent ran without record_gradients=true")
    return log.arrays()
