"""The chapter-3/5 step rules inside the actor-critics (actor_step=normalised|lm|eig with an
online Hessian): each actor update is the rule's step on the agent's own ascent direction,
computed here independently from a twin agent that stops just before the update."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from lrsel.agents import agent_class
from lrsel.agents.second_order import OnlineHessian
from lrsel.cli import main
from lrsel.critics.overfit import feasible_value_range
from lrsel.features import RbfGrid
from lrsel.policies import GaussianPolicy
from lrsel.spec import load_spec

PEND = "pendulum-swingup"


def _first_update(agent, steps=600, seed=0):
    """(agent before, agent after, s, a, r) of the first step with an actor update."""
    rng = np.random.default_rng(seed)
    for s in rng.uniform([-3, -20], [3, 20], (steps, 2)):
        twin = copy.deepcopy(agent)
        before = agent.actor_updates
        a = agent.act(s)
        r = -float(a @ a) - float(s @ s)
        agent.observe(s, a, r, 0.9 * s, False)
        if agent.actor_updates > before:
            return twin, agent, s, a, r
    pytest.fail(f"no actor update in {steps} steps")


def _direction(twin, s, a, r):
    """The ascent direction the twin would step on at this update (F w for VAC, w for NAC),
    and its Hessian estimate with this step's sample added."""
    twin.act(s)
    psi = twin.policy.score_from(twin._phi, a, twin._mu)
    if twin.hessian is not None and twin.hessian.per_step:
        twin.hessian.observe_step(twin._phi, psi, r, twin.critic.value(s))
    twin.fisher.add(twin._phi)
    twin.critic.observe(s, r, 0.9 * s, False, psi=psi)
    w = twin.critic.w
    g = twin.fisher.vanilla(w) if twin.step_kind == "vanilla" else w
    return g, None if twin.hessian is None else twin.hessian.hessian()


@pytest.mark.parametrize("name", ["vac-lstd", "nac-lstd"])
def test_normalised_rule_steps_alpha_along_the_ascent_direction(name):
    spec = load_spec(PEND)
    agent = agent_class(name).build(spec, {"actor_step": "normalised", "alpha_a": 0.2}, rng=3)
    twin, after, s, a, r = _first_update(agent)
    g, _ = _direction(twin, s, a, r)
    np.testing.assert_allclose(after.policy.params - twin.policy.params,
                               0.2 * g / np.linalg.norm(g), rtol=1e-9, atol=1e-12)  # fmt: skip


def test_eig_rule_with_h2_steps_by_the_inverse_largest_eigenvalue():
    spec = load_spec(PEND)
    over = {"actor_step": "eig", "hessian": "h2"}
    agent = agent_class("vac-lstd").build(spec, over, rng=3)
    twin, after, s, a, r = _first_update(agent)
    g, H = _direction(twin, s, a, r)
    lam = np.linalg.eigvalsh(H)
    assert lam.max() <= 1e-9 * abs(lam).max()  # H2 with shifted values ≥ 0: ⪯ 0
    alpha = 1.0 / np.abs(lam).max()
    np.testing.assert_allclose(after.policy.params - twin.policy.params, alpha * g,
                               rtol=1e-6, atol=1e-12)  # fmt: skip


def test_lm_rule_with_hmdp_is_the_damped_ascent_step():
    spec = load_spec(PEND)
    agent = agent_class("nac-lstd").build(spec, {"actor_step": "lm", "hessian": "hmdp"}, rng=3)
    twin, after, s, a, r = _first_update(agent)
    g, H = _direction(twin, s, a, r)
    H = 0.5 * (H + H.T)
    lam = np.linalg.eigvalsh(H)
    kappa = max(lam.max(), 0.0) + np.abs(lam).max()  # κ0 of the first Hessian (lrsel.steps)
    step = np.linalg.solve(kappa * np.eye(len(g)) - H, g)
    np.testing.assert_allclose(after.policy.params - twin.policy.params, step,
                               rtol=1e-6, atol=1e-12)  # fmt: skip


def test_online_h2_is_the_mean_of_shifted_values_times_the_log_hessian():
    spec = load_spec(PEND)
    low, high = np.array([-np.pi, -25.0]), np.array([np.pi, 25.0])
    policy = GaussianPolicy(RbfGrid(low, high, [3, 3]), 1, 0.7)
    v_min, _ = feasible_value_range(spec, low, high)
    p = {"hessian": "h2", "h2_clip": True, "h2_forget": 1.0}
    h = OnlineHessian(p, policy, spec.discount, v_min)
    rng = np.random.default_rng(1)
    S = rng.uniform([-3, -20], [3, 20], (50, 2))
    V = rng.uniform(v_min - 100, 0.0, 50)  # some below V_min: clipped to 0 after the shift
    expected = np.zeros((9, 9))
    for s, v in zip(S, V, strict=True):
        phi = policy.phi(s)
        h.observe_step(phi, None, 0.0, v)
        expected += -max(v - v_min, 0.0) * np.outer(phi, phi) / 0.7**2
    np.testing.assert_allclose(h.hessian(), expected / 50, rtol=1e-12)


def test_asp_is_refused_as_an_online_hessian(capsys):
    code = main(["run", PEND, "--agent", "vac-lstd", "--set", "actor_step=eig",
                 "--set", "hessian=asp", "--trials", "1", "--quiet"])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "hessian=asp" in err[0]


def test_thesis_rule_is_the_default_and_untouched():
    spec = load_spec(PEND)
    agent = agent_class("vac-lstd").build(spec, {}, rng=3)
    assert agent.p["actor_step"] == "fixed" and agent.step_rule is None and agent.hessian is None
    twin, after, s, a, r = _first_update(agent)
    g, _ = _direction(twin, s, a, r)
    np.testing.assert_allclose(after.policy.params - twin.policy.params, agent.p["alpha_a"] * g,
                               rtol=1e-12, atol=1e-15)  # fmt: skip
