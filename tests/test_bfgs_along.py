"""Table 5-2's BFGS along VAC's and NAC's own actor updates (lrsel.bfgs_along)."""

from __future__ import annotations

import numpy as np
import pytest

from lrsel.agents import agent_class
from lrsel.bfgs_along import bfgs_along, table_5_2, update_path
from lrsel.experiment import RunConfig, new_agent, run_repetition
from lrsel.spec import load_spec

PEND = "pendulum-swingup"


@pytest.mark.parametrize("name", ["vac-lstd", "nac-lstd"])
def test_update_path_is_the_agents_own_sequence_of_parameters(name):
    """One trial from a nonzero ϑ₀: the reconstructed ϑ_k plus the last step is the agent's
    final policy, there is one row per actor update, and the gradients are the logged
    ones (F w for VAC, w for NAC)."""
    spec = load_spec(PEND)
    params = agent_class(name).resolve_params(spec, {"record_gradients": True})
    config = RunConfig(PEND, name, params, trials=1, seed=3)
    agent = new_agent(config, 0)
    theta0 = np.random.default_rng(1).uniform(-1, 1, agent.policy.n_params)
    agent.policy.params = theta0
    run_repetition(config, 0, agent=agent)
    log = agent.gradients.arrays()
    thetas, J, steps = update_path(log, theta0, agent.step_kind, params["alpha_a"])
    assert agent.actor_updates >= 5 and len(thetas) == agent.actor_updates
    np.testing.assert_array_equal(thetas[0], theta0)
    np.testing.assert_allclose(thetas[-1] + steps[-1], agent.policy.params, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.diff(thetas, axis=0), steps[:-1], rtol=0, atol=1e-12)
    used = log["Fw" if name == "vac-lstd" else "w"][log["updated"] == 1]
    np.testing.assert_array_equal(J, used)
    if name == "nac-lstd":  # normalised NAC: every step has length α_a
        np.testing.assert_allclose(np.linalg.norm(steps, axis=1), params["alpha_a"])


def test_one_dimensional_bfgs_is_the_secant_slope_and_table_statistics_follow():
    """n = 1: one BFGS update from any H₀ gives q/Δx; on J(ϑ) = −aϑ that is −a exactly.
    Over repetitions with different a, the Table 5-2 mean and std of the largest
    eigenvalue are then those of −a."""
    a = np.array([0.5, 2.0, 7.0, 30.0])
    eigs = []
    for ai in a:
        thetas = np.array([[1.0], [1.0 + 0.3 * ai]])  # one ascent step of size 0.3·J
        est = bfgs_along(thetas, -ai * thetas, h0=1.0)
        assert est.updates == 1
        eigs.append(np.linalg.eigvalsh(est.hessian()))
    np.testing.assert_allclose(np.ravel(eigs), -a, rtol=1e-12)
    t = table_5_2(eigs)
    assert t["lam_max"] == pytest.approx([-a.mean(), a.std(ddof=1)], rel=1e-12)
    assert t["lam_absmax"] == pytest.approx(t["lam_max"], rel=1e-12)
    assert t["negative_definite"] == 1.0 and t["absmax_positive"] == 0.0 and t["n"] == 4


def test_table_statistics_read_largest_by_value_and_by_magnitude():
    eigs = [np.array([-9.0, 1.0, 2.0]), np.array([-1.0, 3.0, 0.5]), np.array([-4.0, -2.0, -1.0])]
    t = table_5_2(eigs)
    assert t["lam_max"] == pytest.approx([np.mean([2, 3, -1]), np.std([2, 3, -1], ddof=1)])
    assert t["lam_absmax"] == pytest.approx([np.mean([-9, 3, -4]), np.std([-9, 3, -4], ddof=1)])
    assert t["absmax_positive"] == pytest.approx(1 / 3)
    assert t["negative_definite"] == pytest.approx(1 / 3)


@pytest.mark.parametrize("h0", [1.0, -1.0])
def test_few_updates_leave_h0_eigenvalues_so_h0_identity_is_never_negative_definite(h0):
    """Each update (5-19) is rank 2 in span{q, H̃Δx}: after K updates on a concave quadratic
    (exact gradients, gradient-ascent steps) at least n − 2K eigenvalues equal h₀ — so from
    H₀ = I with 2K < n the estimate keeps λ_max ≥ 1 although the true Hessian is negative
    definite; and every update meets the secant condition H̃Δx = q = −AΔx."""
    rng = np.random.default_rng(4)
    n, K = 20, 6
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    A = (Q * rng.uniform(1.0, 10.0, n)) @ Q.T
    x = rng.normal(size=n)
    thetas = []
    for _ in range(K + 1):
        thetas.append(x.copy())
        x = x + 0.05 * (-A @ x)
    thetas = np.array(thetas)
    est = bfgs_along(thetas, -(A @ thetas.T).T, h0=h0)
    assert est.updates == K
    lam = np.linalg.eigvalsh(est.hessian())
    assert np.sum(np.isclose(lam, h0, rtol=0, atol=1e-9)) >= n - 2 * K
    dx = thetas[-1] - thetas[-2]
    np.testing.assert_allclose(est.hessian() @ dx, -A @ dx, rtol=1e-8, atol=1e-10)
    if h0 > 0:
        assert lam[-1] >= 1.0 - 1e-9 and np.all(np.linalg.eigvalsh(-A) < 0)
