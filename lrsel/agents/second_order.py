"""Parameter groups for actor step rules and policy-Hessian estimators (chapters 3, 5).

An actor-critic includes ``actor_step_params()`` (and ``hessian_params()`` when a rule may
need a Hessian) in its ``params`` and builds the components with ``make_actor_step`` and
``make_hessian``::

    params = {..., "alpha_a": Float(0.3, ...), **actor_step_params(), **hessian_params()}
    self.step = make_actor_step(self.p)                 # lrsel.steps
    if self.step.needs_hessian:
        self.hessian = make_hessian(self.p, n_params, gamma)   # lrsel.hessians

``--set actor_step=fixed|normalised|lm|eig`` and ``--set hessian=hmdp|gauss-newton|h2|bfgs|asp``
then choose them by name. How the agent feeds an estimator (per step, per actor update, per
pair of perturbed episodes) is the agent's job; see each estimator's docstring.
"""

from __future__ import annotations

from typing import Any

from lrsel.agents.params import Bool, Choice, Float, Param
from lrsel.hessians import H2, HESSIANS, Asp, Bfgs, GaussNewton, Hmdp
from lrsel.steps import (
    STEP_RULES,
    ActorStep,
    EigenvalueStep,
    FixedStep,
    LevenbergMarquardtStep,
    NormalisedStep,
)

__all__ = [
    "OnlineHessian",
    "actor_step_params",
    "hessian_params",
    "make_actor_step",
    "make_hessian",
]


def actor_step_params(default: str = "fixed") -> dict[str, Param]:
    """The actor step rule and its LM settings; the learning rate α of ``fixed`` and
    ``normalised`` is the agent's own parameter (``alpha_a`` by default)."""
    return {
        "actor_step": Choice(default, "actor step: fixed α g, normalised α g/|g|, lm "
                             "(Levenberg–Marquardt, ch. 3) or eig (g/|λ_absmax(H)|, 5-1-3)",
                             STEP_RULES),
        "lm_damping": Choice("dias", "LM damping: dias (eq. 3-11) or trust-region (eq. 3-9)",
                             ("dias", "trust-region")),
        "lm_scaling": Choice("identity", "LM scaling D: identity or more (eq. 3-6)",
                             ("identity", "more")),
        "lm_kappa0": Float(0.0, "initial LM damping κ0; 0: max(λmax,0)+|λ|max of the first H",
                           0.0),
        "lm_radius0": Float(1.0, "initial trust-region bound Z0 on |DΔϑ|", 0.0, above=True,
                            unit="policy parameter units"),
        "lm_retract": Bool(False, "retract an LM step whose improvement ratio is negative"),
    }  # fmt: skip


def make_actor_step(p: dict[str, Any], alpha_key: str = "alpha_a") -> ActorStep:
    """The step rule ``p["actor_step"]`` with the agent's learning rate ``p[alpha_key]``."""
    rule = p["actor_step"]
    if rule == "fixed":
        return FixedStep(p[alpha_key])
    if rule == "normalised":
        return NormalisedStep(p[alpha_key])
    if rule == "eig":
        return EigenvalueStep()
    if rule == "lm":
        return LevenbergMarquardtStep(
            damping=p.get("lm_damping", "dias"),
            scaling=p.get("lm_scaling", "identity"),
            kappa0=p.get("lm_kappa0", 0.0) or None,
            radius0=p.get("lm_radius0", 1.0),
            retract=p.get("lm_retract", False),
        )
    raise ValueError(f"actor_step: expected one of {', '.join(STEP_RULES)}, got {rule!r}")


def hessian_params(default: str = "h2") -> dict[str, Param]:
    """Which policy-Hessian estimator a step that needs one uses, and its settings."""
    return {
        "hessian": Choice(default, "policy Hessian estimator (ch. 5): hmdp (Alg. 5.1), "
                          "gauss-newton (5-3), h2 (5-13..5-18), bfgs (5-19), asp (5-21)",
                          HESSIANS),
        "hmdp_discount_new_term": Bool(True, "HMDP trace z <- γ(z + ψ) as printed (false: "
                                       "Kakade's γz + ψ)"),
        "h2_clip": Bool(True, "H2 weight max(V, 0) (eq. 5-17); false: V itself"),
        "h2_forget": Float(1.0, "H2 sum discount after each actor update (η_H; 1 keeps all)",
                           0.0, 1.0),
        "bfgs_h0": Float(1.0, "BFGS initial Hessian H0 = h0 I (eq. 5-19: I)"),
        "asp_chi": Float(0.1, "ASP perturbation size χ (section 5-2-2)", 0.0, above=True,
                         unit="policy parameter units"),
        "asp_feedback": Bool(False, "ASP with Spall's (2009) feedback term (not in the "
                             "thesis)"),
    }  # fmt: skip


def make_hessian(p: dict[str, Any], n: int, gamma: float):
    """The estimator ``p["hessian"]`` for n policy parameters and discount γ."""
    which = p["hessian"]
    if which == "hmdp":
        return Hmdp(n, gamma, p.get("hmdp_discount_new_term", True))
    if which == "gauss-newton":
        return GaussNewton(n)
    if which == "h2":
        return H2(n, p.get("h2_clip", True))
    if which == "bfgs":
        return Bfgs(n, p.get("bfgs_h0", 1.0))
    if which == "asp":
        return Asp(n, p.get("asp_chi", 0.1), p.get("asp_feedback", False))
    raise ValueError(f"hessian: expected one of {', '.join(HESSIANS)}, got {which!r}")


class OnlineHessian:
    """A policy-Hessian estimator fed along an online actor-critic's own run (the actor
    steps ``lm`` and ``eig`` ask it for H at every actor update).

    What each estimator receives (our choices: the thesis measures them at a fixed policy,
    chapter 5, and gives no online schedule):

    * ``hmdp``: per step ψ, ∂²ln π = −blockdiag(φφᵀ/σ²) and r (Algorithm 5.1), traces
      restarted per trial; the sums run over the whole run, across actor updates;
    * ``h2``: per step ∂²ln π and the critic's value of the state, shifted by
      −V_min = −r_min/(1 − γ) so that every value of the shifted rewards r − r_min is ≥ 0
      (eq. 5-16; r_min over the critic's grid, ``lrsel.critics.overfit``); the sum is
      discounted by ``h2_forget`` after each actor update;
    * ``gauss-newton`` and ``bfgs``: the ascent direction at each actor update (BFGS with
      the actor parameters there, eqs. 5-19, 5-20);
    * ``asp`` needs the gradient at pairs of perturbed policies, which an online actor does
      not see: refused (``scripts/reproduce_hessian.py`` measures it offline).
    """

    def __init__(self, p: dict[str, Any], policy, gamma: float, v_min: float) -> None:
        self.kind = p["hessian"]
        if self.kind == "asp":
            raise ValueError(
                "hessian=asp needs gradients at perturbed policies, which an online actor "
                "does not have; use hmdp, gauss-newton, h2 or bfgs"
            )
        self.policy = policy
        self.v_min = float(v_min)
        self.forget_h2 = p.get("h2_forget", 1.0)
        self.estimator = make_hessian(p, policy.n_params, gamma)

    @property
    def per_step(self) -> bool:
        return self.kind in ("hmdp", "h2")

    def begin_trial(self) -> None:
        if self.kind == "hmdp":
            self.estimator.begin_trial()

    def observe_step(self, phi, psi, r: float, value: float) -> None:
        """One step at (s, a): φ(s), ψ(s, a), the reward r and the critic's V(s)."""
        if self.kind == "hmdp":
            self.estimator.observe(psi, -self.policy.fisher_term(phi), r)
        elif self.kind == "h2":
            self.estimator.observe(-self.policy.fisher_term(phi), value - self.v_min)

    def observe_update(self, theta, g) -> None:
        """At an actor update, before the step: the parameters ϑ and the ascent direction."""
        if self.kind == "gauss-newton":
            self.estimator.observe(g)
        elif self.kind == "bfgs":
            self.estimator.observe(theta, g)

    def after_update(self) -> None:
        if self.kind == "h2":
            self.estimator.forget(self.forget_h2)

    def hessian(self):
        return self.estimator.hessian()
