"""The actor-critic agents and their actor blocks against hand-computed values, closed-form
gradients, the discounted LQR gain, and learning on the pendulum.

ψ = ∂ln π/∂ϑ and ∂²ln π/∂ϑ² against finite differences (1-D and 2-D actions) are in
tests/test_policies.py; the LSTD-Q forgetting algebra of one critic is in tests/test_critics.py.
"""

import copy
import math
import types

import learning
import numpy as np
import pytest
import scipy.linalg as sla
from threadpoolctl import threadpool_limits

from lrsel.actors import AngleTest, FisherEstimate, actor_step, angle_deg
from lrsel.agents import agent_class
from lrsel.analysis import learned_a_regulator
from lrsel.critics import TdQCritic
from lrsel.experiment import RunConfig, new_agent, run_repetition
from lrsel.features import PolynomialBasis, RbfGrid
from lrsel.policies import GaussianPolicy
from lrsel.spec import load_spec

PEND, ARM = "pendulum-swingup", "arm-regulator"
AC_AGENTS = learning.AC_AGENTS


# -- angle test and forgetting rules, by hand ---------------------------------------------
def test_angle_between_vectors_in_degrees():
    assert angle_deg(np.array([1.0, 0.0]), np.array([1.0, 1.0])) == pytest.approx(45.0)
    assert angle_deg(np.array([1.0, 0.0]), np.array([-2.0, 0.0])) == pytest.approx(180.0)
    assert angle_deg(np.array([3.0, 4.0]), np.array([6.0, 8.0])) == pytest.approx(0.0, abs=1e-6)
    assert angle_deg(np.zeros(2), np.array([1.0, 0.0])) == math.inf
    assert angle_deg(np.array([np.nan, 1.0]), np.array([1.0, 0.0])) == math.inf


def test_angle_test_compares_each_estimate_with_the_previous_one():
    test = AngleTest(1.0, 2)
    near = np.array([1.0, math.tan(math.radians(0.9))])  # 0.9° from the x axis
    far = np.array([1.0, math.tan(math.radians(2.0))])  # 2° from the x axis, 1.1° from near
    assert not test.passed(np.array([1.0, 0.0]))  # the first estimate: previous is zero
    assert test.passed(near) and test.last_angle == pytest.approx(0.9)
    assert not test.passed(far) and test.last_angle == pytest.approx(1.1)
    assert test.passed(far)  # the same estimate again: 0°
    test.restart(np.array([0.0, 1.0]))
    assert not test.passed(far)


def test_fisher_estimate_sums_forgets_and_divides_by_hand():
    sigma, eta = 2.0, 0.5
    f = FisherEstimate(2, sigma, eta)
    p1, p2, p3 = np.array([1.0, 0.0]), np.array([1.0, 1.0]), np.array([0.0, 2.0])
    f.add(p1)
    f.add(p2)
    f.forget()  # Φ ← η Φ, N ← η N (4-8)
    f.add(p3)
    S = 0.5 * (np.outer(p1, p1) + np.outer(p2, p2)) + np.outer(p3, p3)  # [[1, .5], [.5, 4.5]]
    N = 0.5 * 2 + 1
    assert f.N == N
    np.testing.assert_allclose(f.matrix(), S / (N * sigma**2))
    np.testing.assert_allclose(f.matrix(), [[0.125, 0.0625], [0.0625, 0.5625]])
    w = np.array([2.0, -1.0])
    np.testing.assert_allclose(f.vanilla(w), [0.1875, -0.4375])


def test_fisher_estimate_of_two_action_components_is_the_mean_fisher_term():
    pi = GaussianPolicy(RbfGrid([-1, -1], [1, 1], [3, 2]), 2, [0.5, 2.0])
    f = FisherEstimate(pi.n_features, pi.sigma, 0.9)
    rng = np.random.default_rng(2)
    terms = []
    for s in rng.uniform(-1, 1, (7, 2)):
        phi = pi.phi(s)
        f.add(phi)
        terms.append(pi.fisher_term(phi))  # blockdiag_j(φφᵀ/σ_j²), computed by the policy
    np.testing.assert_allclose(f.matrix(), np.mean(terms, axis=0), rtol=1e-12)
    w = rng.normal(size=pi.n_params)
    np.testing.assert_allclose(f.vanilla(w), f.matrix() @ w, rtol=1e-12)


def test_actor_steps():
    w, Fw = np.array([3.0, 4.0]), np.array([1.0, -1.0])
    np.testing.assert_allclose(actor_step("vanilla", 0.5, w, Fw), [0.5, -0.5])
    np.testing.assert_allclose(actor_step("natural", 0.5, w, Fw), [1.5, 2.0])
    np.testing.assert_allclose(actor_step("normalised", 0.5, w, Fw), [0.3, 0.4])
    np.testing.assert_allclose(actor_step("normalised", 0.5, np.zeros(2), Fw), [0.0, 0.0])


def test_td_q_critic_step_and_forgetting_by_hand():
    f = PolynomialBasis(-1.0, 1.0, 1)  # φ_c(s) = [1, s]
    c = TdQCritic(f, 1, alpha=0.5, gamma=0.9, lam=0.5)
    c.params[:] = [1.0, 2.0, 3.0]  # θ = [1, 2], w = 3
    c.trace[:] = [0.2, 0.4, 0.6]
    delta = c.observe([0.5], -1.0, [-0.5], psi=[2.0])
    # δ = r + γ θᵀφ(s') − θᵀφ(s) − ψ w = −1 + 0.9·0 − 2 − 6
    assert delta == pytest.approx(-9.0)
    e = np.array([0.1 + 1.0, 0.2 + 0.5, 0.3 + 2.0])
    np.testing.assert_allclose(c.trace, e)
    np.testing.assert_allclose(c.params, np.array([1.0, 2.0, 3.0]) + 0.5 * -9.0 * e)
    before_theta, before_w = c.theta.copy(), c.w.copy()
    c.forget(0.25)  # w and its trace forgotten, θ and its trace kept
    np.testing.assert_allclose(c.theta, before_theta)
    np.testing.assert_allclose(c.w, 0.25 * before_w)
    np.testing.assert_allclose(c.trace, e * [1.0, 1.0, 0.25])


def _drive(agent, s, rng, sigma=1.0):
    """One transition from s of the pendulum-like one-step problem used below."""
    a = agent.act(s)
    agent.observe(s, a, -float(a @ a) + rng.normal(), s + 0.01, False)
    return a


def test_vac_update_forgets_critic_and_fisher_as_algorithm_4_1():
    spec = load_spec(PEND)
    agent = agent_class("vac-lstd").build(spec, {"eta_c": 0.7, "eta_F": 0.4}, rng=3)
    rng = np.random.default_rng(0)
    states = rng.uniform([-3, -20], [3, 20], (400, 2))
    for s in states:
        twin = copy.deepcopy(agent)
        before = agent.actor_updates
        a = agent.act(s)
        agent.observe(s, a, -float(a @ a) - s @ s, s * 0.9, False)
        if agent.actor_updates == before:
            continue
        # the twin makes the same step without the actor part (lines 4-10 only)
        twin.act(s)
        psi = twin.policy.score_from(twin._phi, a, twin._mu)
        twin.fisher.add(twin._phi)
        twin.critic.observe(s, -float(a @ a) - s @ s, s * 0.9, False, psi=psi)
        twin.critic.system.flush()  # the buffered rank-one terms into A
        A, b, e = twin.critic.system.A.copy(), twin.critic.system.b.copy(), twin.critic.trace
        w, Fw = twin.critic.w.copy(), twin.fisher.vanilla(twin.critic.w)
        q, n = agent.p["q"], A.shape[0]
        np.testing.assert_allclose(agent.policy.params, twin.policy.params + 0.3 * Fw)  # l. 14
        agent.critic.system.flush()
        np.testing.assert_allclose(agent.critic.system.A, 0.7 * A + 0.3 * q * np.eye(n))  # 4-10
        np.testing.assert_allclose(agent.critic.system.b, 0.7 * b)
        np.testing.assert_allclose(agent.critic.trace, 0.7 * e)
        assert agent.fisher.N == pytest.approx(0.4 * twin.fisher.N)  # line 16
        np.testing.assert_allclose(agent.fisher.S, 0.4 * twin.fisher.S)
        assert np.linalg.norm(w) > 0
        break
    else:
        pytest.fail("no actor update in 400 steps")


# -- the one-step Gaussian bandit: closed-form vanilla and natural gradients ------------
BANDIT_CASES = [
    # task, RBF counts, state box scale, samples, tolerance vanilla, tolerance natural
    pytest.param(PEND, [2, 2], 1.0, (400, 6400), 0.03, 0.10, id="pendulum-1d-action",
                 marks=pytest.mark.slow),
    pytest.param(ARM, [2, 2, 2, 2], 2.0, (2000, 32000), 0.06, 0.20, id="arm-2d-action",
                 marks=pytest.mark.slow),
]  # fmt: skip


@pytest.mark.parametrize("task,counts,scale,samples,tol_vanilla,tol_natural", BANDIT_CASES)
def test_vac_and_nac_gradient_estimates_converge_to_the_bandit_gradients(
    task, counts, scale, samples, tol_vanilla, tol_natural
):
    """States s ~ U(box) (the RBF box times ``scale``), one step each (terminal), reward
    r = −|a − K φ(s)|² with a ~ 𝒩(0, diag σ²) (ϑ = 0, no actor update). Then
    J(ϑ) = E[−|μ − Kφ|²] − Σσ²: the vanilla gradient is 2 κ_j M per action row j
    (M = E[φφᵀ], κ_j the row of K) and the natural gradient F⁻¹∇J is 2 σ_j² κ_j exactly.

    Stated tolerances: VAC's F·w within ``tol_vanilla`` (Euclidean, relative) and NAC's w
    within ``tol_natural`` in the Fisher metric ‖ŵ − w‖_F/‖w‖_F (the metric of the policy
    change; the Euclidean error is dominated by the directions in which M is nearly singular,
    the spread that section 4-3 reports), and both errors at least 2.5× smaller after 16× the
    samples (1/√N would give 4×)."""
    spec = load_spec(task)
    lo = np.array(spec.agent_defaults["*"]["rbf_low"])
    hi = np.array(spec.agent_defaults["*"]["rbf_high"])
    mid, half = (lo + hi) / 2, (hi - lo) / 2 * scale
    rng = np.random.default_rng(5)
    for name in ("vac-lstd", "nac-lstd"):
        over = {"rbf_count": counts, "actor_updates": False, "lam": 0.0, "q": 1e-6}
        agent = agent_class(name).build(spec, over, rng=1)
        n, m = agent.features.n_features, spec.action_dim
        sigma = agent.policy.sigma
        K = rng.uniform(-1.0, 1.0, (m, n)) * 3 * sigma[:, None]
        natural = (2 * sigma[:, None] ** 2 * K).reshape(-1)
        Phi = agent.features(rng.uniform(mid - half, mid + half, (200_000, len(lo))))
        M = Phi.T @ Phi / len(Phi)  # an independent Monte Carlo estimate of E[φφᵀ]
        F = np.kron(np.diag(1 / sigma**2), M)
        vanilla = F @ natural  # = 2 (K M) row by row
        errs, steps = [], 0
        for target in samples:
            with threadpool_limits(limits=1):
                while steps < target:
                    s = rng.uniform(mid - half, mid + half)
                    a = agent.act(s)
                    r = -float(np.sum((a - K @ agent.features(s)) ** 2))
                    agent.observe(s, a, r, s, True)
                    steps += 1
            w = agent.critic.w
            if name == "vac-lstd":
                d = agent.fisher.vanilla(w) - vanilla
                errs.append(np.linalg.norm(d) / np.linalg.norm(vanilla))
            else:
                d = w - natural
                errs.append(math.sqrt(d @ F @ d / (natural @ F @ natural)))
        tol = tol_vanilla if name == "vac-lstd" else tol_natural
        assert errs[-1] < tol, (name, errs)
        assert errs[-1] < errs[0] / 2.5, (name, errs)
        assert agent.actor_updates == 0 and not agent.policy.params.any()


# -- scalar linear system, quadratic cost, linear policy: the discounted LQR gain ----------
A_SYS, B_SYS, Q_COST, P_COST, GAMMA = 0.9, 0.5, 1.0, 1.0, 0.95


def lqr_gain() -> float:
    """u = −K x maximising E Σ γᵏ r, r = −(q x² + p u²): the DARE of (√γ a, √γ b)."""
    a, b = math.sqrt(GAMMA) * A_SYS, math.sqrt(GAMMA) * B_SYS
    P = sla.solve_discrete_are(np.array([[a]]), np.array([[b]]), [[Q_COST]], [[P_COST]])[0, 0]
    return GAMMA * B_SYS * P * A_SYS / (P_COST + GAMMA * B_SYS**2 * P)


def scalar_lqr_agent(name: str, overrides: dict):
    spec = load_spec(PEND)
    params = agent_class(name).resolve_params(spec, overrides)
    task = types.SimpleNamespace(
        name="scalar-lqr", state_dim=1, action_dim=1, discount=GAMMA,
        action_low=np.array([-np.inf]), action_high=np.array([np.inf]),
    )  # fmt: skip
    actor = PolynomialBasis(-2.0, 2.0, 1)  # [1, x/2]: μ = ϑ₀ + ϑ₁ x/2
    critic = PolynomialBasis(-2.0, 2.0, 2)  # [1, x/2, x²/4]: V of a linear policy exactly
    cls = agent_class(name)
    return cls(task, params, np.random.default_rng(0), features=actor, critic_features=critic)


@pytest.mark.slow
@pytest.mark.parametrize(
    "name,overrides",
    [
        ("vac-lstd", {"alpha_a": 0.005, "lam": 0.6, "eta_c": 0.99, "eta_F": 0.9}),
        ("nac-lstd", {"alpha_a": 0.002, "lam": 0.6, "eta_c": 0.99, "normalise": False}),
    ],
)
def test_vac_and_nac_converge_to_the_discounted_lqr_gain(name, overrides):
    """x' = a x + b u, r = −(q x² + p u²), 20-step trials from x₀ ~ U(−1, 1), μ = ϑ₀ + ϑ₁x/2,
    σ = 0.3: the Gaussian policy's Q differs from the deterministic one by a constant, so the
    policy-gradient fixed point is the discounted LQR gain K* (scipy's DARE). With a constant
    α_a the iterates keep fluctuating around it (about ±10 % here); their average over the
    last 1000 of 1500 trials (Polyak–Ruppert) is within 5 % of K*, and ϑ₀ stays near 0.
    NAC runs unnormalised (Algorithm 2.1): a normalised step α w/‖w‖ does not shrink near the
    optimum, so it random-walks there."""
    agent = scalar_lqr_agent(name, {**overrides, "sigma": 0.3, "q": 1e-3})
    rng = np.random.default_rng(1)
    K_star = lqr_gain()
    gains, biases = [], []
    with threadpool_limits(limits=1):
        for _ in range(1500):
            x = rng.uniform(-1.0, 1.0, 1)
            agent.begin_trial(x)
            for _ in range(20):
                u = agent.act(x)
                x2 = A_SYS * x + B_SYS * u
                agent.observe(x, u, -float(Q_COST * x @ x + P_COST * u @ u), x2, False)
                x = x2
            agent.end_trial()
            gains.append(-agent.policy.params[1] / 2.0)
            biases.append(agent.policy.params[0])
    assert agent.actor_updates > 10_000
    assert np.mean(gains[500:]) == pytest.approx(K_star, rel=0.05), (np.mean(gains[500:]), K_star)
    assert abs(np.mean(biases[500:])) < 0.05 * K_star


# -- the agents learn the pendulum swing-up and the arm regulator (tests/learning.py) ------
@pytest.mark.slow
@pytest.mark.parametrize("name", AC_AGENTS)
def test_pendulum_return_rises_above_the_zero_action_policy(name):
    zero = run_repetition(RunConfig(PEND, "zero", {}, trials=1), 0)[0][1]
    assert zero == pytest.approx(learning.PEND_ZERO_RETURN, rel=1e-3)
    learning.assert_one_repetition_passes(f"pendulum-{name}")


@pytest.mark.parametrize(
    ("returns", "stops", "learned"),
    [
        ([-50000.0] * 5 + [-20000.0] * 10, [0] * 13 + [1, 1], True),
        ([-50000.0] * 5 + [-20000.0] * 10, [0] * 12 + [1, 1, 1], False),  # 3 at a stop
        ([-50000.0] * 5 + [-42000.0] * 10, [0] * 15, False),  # beats zero by < 1e4
        ([-25000.0] * 5 + [-20000.0] * 10, [0] * 15, False),  # no rise over the first 5
    ],
)
def test_the_regulator_criterion(returns, stops, learned):
    assert bool(learned_a_regulator(np.array(returns), np.array(stops), -50000.0)) is learned


def test_the_regulator_criterion_per_repetition_of_a_run():
    # the four curves above as the (R, T) arrays of one run, as scripts/arm_ac_summary.py
    # passes them: one verdict per repetition
    returns = np.array(
        [[-50000.0] * 5 + [-20000.0] * 10] * 2
        + [[-50000.0] * 5 + [-42000.0] * 10, [-25000.0] * 5 + [-20000.0] * 10]
    )
    stops = np.zeros((4, 15), dtype=int)
    stops[0, -2:] = 1
    stops[1, -3:] = 1
    verdict = learned_a_regulator(returns, stops, -50000.0)
    assert verdict.tolist() == [True, False, False, False]


@pytest.mark.slow
@pytest.mark.parametrize("name", AC_AGENTS)
def test_arm_learns_a_regulator_without_crashing_into_a_stop(name):
    zero = run_repetition(RunConfig(ARM, "zero", {}, trials=4), 0)
    assert [r[1] for r in zero] == pytest.approx([learning.ARM_ZERO_RETURN] * 4, rel=1e-6)
    learning.assert_one_repetition_passes(f"arm-{name}")


# -- options and viewer methods ------------------------------------------------------------
def test_fixed_policy_mode_and_the_gradient_log():
    spec = load_spec(PEND)
    over = {"actor_updates": False, "record_gradients": True}
    params = agent_class("vac-lstd").resolve_params(spec, over)
    config = RunConfig(PEND, "vac-lstd", params, trials=2)
    agent = new_agent(config, 0)
    run_repetition(config, 0, agent=agent)
    log = agent.gradients.arrays()
    assert agent.actor_updates == 0 and not agent.policy.params.any()
    assert set(log["updated"][:-1]) <= {0, -1} and log["updated"][-1] == -1
    assert (log["updated"] == -1).sum() == 2  # one end-of-trial row per trial
    np.testing.assert_allclose(log["w"][-1], agent.critic.w)
    np.testing.assert_allclose(log["Fw"][-1], agent.fisher.matrix() @ agent.critic.w)
    assert (log["updated"] == 0).sum() > 0  # the angle test passed (and was logged)

    config = RunConfig(PEND, "nac-lstd", agent_class("nac-lstd").resolve_params(spec,
                       {"record_gradients": True}), trials=2)  # fmt: skip
    agent = new_agent(config, 0)
    run_repetition(config, 0, agent=agent)
    assert (agent.gradients.arrays()["updated"] == 1).sum() == agent.actor_updates > 0
    log = agent.gradients.arrays()  # NAC's F·w in the log is F of the states visited so far
    np.testing.assert_allclose(log["Fw"][-1], agent.fisher.matrix() @ agent.critic.w)
    assert agent.fisher.N == 200  # η_F = 1: every step of the two trials


def test_nac_without_the_gradient_log_does_not_accumulate_the_fisher_matrix():
    # NAC steps on w alone; its F only feeds the gradient log, and the policy is the same
    spec = load_spec(PEND)
    runs = []
    for log in (False, True):
        params = agent_class("nac-td").resolve_params(spec, {"record_gradients": log})
        agent = new_agent(RunConfig(PEND, "nac-td", params, trials=2), 0)
        run_repetition(RunConfig(PEND, "nac-td", params, trials=2), 0, agent=agent)
        runs.append(agent)
    assert runs[0].fisher.N == 0 and runs[1].fisher.N > 0
    assert runs[0].actor_updates == runs[1].actor_updates > 0
    assert np.array_equal(runs[0].policy.params, runs[1].policy.params)


@pytest.mark.parametrize("name", AC_AGENTS)
def test_viewer_maps_are_the_critic_at_the_policy_mean_and_the_policy_mean(name):
    spec = load_spec(PEND)
    config = RunConfig(PEND, name, agent_class(name).resolve_params(spec), trials=1)
    agent = new_agent(config, 0)
    run_repetition(config, 0, agent=agent)
    axes = [np.linspace(-3, 3, 4), np.linspace(-20, 20, 3)]
    S = np.array([[x, y] for x in axes[0] for y in axes[1]])
    V = agent.value_map(axes).reshape(-1)
    mu = agent.policy.mean(S)
    np.testing.assert_allclose(agent.policy_map(axes).reshape(-1, 1), mu, rtol=1e-10)
    if hasattr(agent.critic, "w"):  # Q(s, μ(s)) = θᵀφ(s) + ψ(s, μ)ᵀw with ψ(s, μ) = 0
        psi = [agent.policy.score(s, m) for s, m in zip(S, mu, strict=True)]
        Q = agent.critic.value(S) + np.array(psi) @ agent.critic.w
        np.testing.assert_allclose(V, Q, rtol=1e-9, atol=1e-9)
    else:
        np.testing.assert_allclose(V, agent.critic.value(S), rtol=1e-9, atol=1e-9)
    low, high = agent.state_domain()
    np.testing.assert_allclose(low, [-np.pi, -25.0])
    np.testing.assert_allclose(high, [np.pi, 25.0])


@pytest.mark.parametrize("name", ("vac-lstd", "nac-lstd", "sac"))
def test_policy_init_uniform_draws_each_entry_in_the_action_box_from_the_seed(name):
    """C8.9's random ϑ₀: ``policy_init=uniform`` draws every policy weight from U(action
    box) (±3 V on the pendulum), from the agent's seed; ``zero`` (the default) is ϑ₀ = 0."""
    spec = load_spec(PEND)
    cls = agent_class(name)
    zero = cls.build(spec, {}, rng=5).policy.weights
    assert zero.shape == (1, 100) and not zero.any()  # 10 × 10 RBFs, one action component
    a = cls.build(spec, {"policy_init": "uniform"}, rng=5).policy.weights
    b = cls.build(spec, {"policy_init": "uniform"}, rng=5).policy.weights
    c = cls.build(spec, {"policy_init": "uniform"}, rng=6).policy.weights
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.all(np.abs(a) <= 3.0)
    # 100 uniform draws on [-3, 3]: mean 0 ± 3 × 0.17, std √3 ± ~0.3, both halves used
    assert abs(a.mean()) < 0.6 and 1.4 < a.std() < 2.1
    assert (a > 1.5).any() and (a < -1.5).any()
