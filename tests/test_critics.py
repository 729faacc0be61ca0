"""Critics: TD(λ), LSTD(λ) (recursive and batched), LSTD-Q(λ) and the LLR critic."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from lrsel.critics import (
    IllConditionedWarning,
    LlrCritic,
    LstdCritic,
    LstdQCritic,
    LstdSystem,
    TdCritic,
)
from lrsel.features import DiscreteActionFeatures, RbfGrid, TriangularGrid

RNG = np.random.default_rng(11)

# A 5-state Markov chain whose transition probabilities are multiples of 1/4, so feeding
# every state its four successors once reproduces P exactly (no sampling error).
SUCC = np.array([[1, 1, 2, 0], [2, 3, 0, 2], [3, 4, 4, 1], [4, 0, 2, 3], [0, 1, 1, 4]])
N_STATES = 5
P = np.zeros((N_STATES, N_STATES))
for _s, _row in enumerate(SUCC):
    for _t in _row:
        P[_s, _t] += 0.25
R = np.array([-1.0, 0.5, -2.0, 0.0, 1.5])
GAMMA = 0.9
V_EXACT = np.linalg.solve(np.eye(N_STATES) - GAMMA * P, R)


def tabular() -> TriangularGrid:
    """One-hot features at integer states 0..4 (hats centred on the integers)."""
    return TriangularGrid(0.0, N_STATES - 1.0, [N_STATES])


def exact_tour(critic, passes: int = 30) -> None:
    for _ in range(passes):
        for s, row in enumerate(SUCC):
            for t in row:
                critic.observe([float(s)], R[s], [float(t)])


def trajectory(features, steps: int, terminal_every: int | None = None):
    """Random transitions (s, r, s', terminal) in the features' box."""
    out = []
    s = RNG.uniform(-1, 1, size=features.dim)
    for k in range(steps):
        s2 = np.clip(s + RNG.normal(scale=0.2, size=features.dim), -1.2, 1.2)
        term = terminal_every is not None and (k + 1) % terminal_every == 0
        out.append((s, float(-s @ s + RNG.normal(scale=0.1)), s2, term))
        s = RNG.uniform(-1, 1, size=features.dim) if term else s2
    return out


def direct_lstd(features, trials, gamma, lam, q, trace_decay="lambda", forget_after=None):
    """LSTD(λ) statistics by explicit loops and np.linalg.solve (independent reference)."""
    n = features.n_features
    A, b = q * np.eye(n), np.zeros(n)
    decay = lam if trace_decay == "lambda" else gamma * lam
    for i, trial in enumerate(trials):
        e = np.zeros(n)
        for s, r, s2, term in trial:
            phi = features(s)
            phi2 = np.zeros(n) if term else features(s2)
            e = decay * e + phi
            A = A + np.outer(e, phi - gamma * phi2)
            b = b + e * r
        if forget_after is not None and i == forget_after[0]:
            eta = forget_after[1]
            A = eta * A + (1 - eta) * q * np.eye(n)
            b = eta * b
    return np.linalg.solve(A, b), A, b


# -- LSTD(λ) ------------------------------------------------------------------------------
@pytest.mark.parametrize("mode", ["per_step", "batched"])
def test_lstd0_tabular_equals_exact_value_function(mode):
    # A₀ = qI biases θ by O(q / visits); q = 1e-8 with 120 visits per state keeps the bias
    # (and the Sherman–Morrison rounding of the per-step mode) below 1e-8
    critic = LstdCritic(tabular(), gamma=GAMMA, lam=0.0, q=1e-8, mode=mode, cond_warn=None)
    exact_tour(critic)
    critic.end_trial()
    np.testing.assert_allclose(critic.theta, V_EXACT, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(critic.value(np.arange(5.0)[:, None]), V_EXACT, rtol=1e-8)


def test_lstd_terminal_transition_uses_zero_next_value():
    # from state 4 the chain terminates; V(4) = R(4) and the others solve a 4-state system
    P_sub = P[:4, :4]
    V4 = R[4]
    rhs = R[:4] + GAMMA * P[:4, 4] * V4
    V_sub = np.linalg.solve(np.eye(4) - GAMMA * P_sub, rhs)
    critic = LstdCritic(tabular(), gamma=GAMMA, lam=0.0, q=1e-8, cond_warn=None)
    for _ in range(30):
        for s, row in enumerate(SUCC):
            for t in row:
                critic.observe([float(s)], R[s], [float(t)], terminal=s == 4)
    critic.end_trial()
    np.testing.assert_allclose(critic.theta, np.r_[V_sub, V4], rtol=1e-8)


@pytest.mark.parametrize("trace_decay", ["lambda", "gamma_lambda"])
def test_recursive_and_batched_lstd_agree_with_direct_solution(trace_decay):
    f = RbfGrid([-1, -1], [1, 1], [5, 5])
    trials = [trajectory(f, 80, terminal_every=40 if i % 2 else None) for i in range(6)]
    kw = dict(gamma=0.97, lam=0.3, q=0.5, trace_decay=trace_decay, buffer_rows=50)
    rec = LstdCritic(f, mode="per_step", **kw)
    bat = LstdCritic(f, mode="batched", **kw)
    for trial in trials:
        for s, r, s2, term in trial:
            d1 = rec.observe(s, r, s2, term)
            d2 = bat.observe(s, r, s2, term)
            assert np.isfinite(d1) and np.isfinite(d2)
        rec.end_trial()
        bat.end_trial()
    theta, A, b = direct_lstd(f, trials, 0.97, 0.3, 0.5, trace_decay)
    np.testing.assert_allclose(rec.theta, bat.theta, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(bat.theta, theta, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(rec.A, A, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(rec.b, b, rtol=1e-12, atol=1e-12)


def test_per_step_lstd_solves_after_every_step_and_returns_td_error():
    f = RbfGrid([-1, -1], [1, 1], [4, 4])
    critic = LstdCritic(f, gamma=0.9, lam=0.5, q=0.5, mode="per_step")
    trial = trajectory(f, 30)
    for k, (s, r, s2, term) in enumerate(trial):
        expected_delta = r + 0.9 * critic.value(s2) - critic.value(s)
        delta = critic.observe(s, r, s2, term)
        assert delta == pytest.approx(expected_delta, rel=1e-10, abs=1e-12)
        theta, _, _ = direct_lstd(f, [trial[: k + 1]], 0.9, 0.5, 0.5)
        np.testing.assert_allclose(critic.theta, theta, rtol=1e-9, atol=1e-10)


def test_batched_lstd_solves_only_at_block_end():
    f = RbfGrid([-1, -1], [1, 1], [4, 4])
    critic = LstdCritic(f, mode="batched", block_trials=2, b0=1.0, q=0.5)
    np.testing.assert_allclose(critic.theta, 2.0)  # θ₀ = b₀ / q
    for _ in range(2):
        for s, r, s2, term in trajectory(f, 20):
            critic.observe(s, r, s2, term)
        theta_before = critic.theta.copy()
        critic.end_trial()
    np.testing.assert_allclose(theta_before, 2.0)  # unchanged inside the block
    assert not np.allclose(critic.theta, 2.0)


@pytest.mark.parametrize("mode", ["per_step", "batched"])
def test_lstd_conditioning_is_reported_and_warned(mode):
    # 7×7 grid, only one corner visited, tiny A₀: the unvisited features keep A ≈ qI while
    # the visited ones grow — the ill-conditioning of section 7-2-2
    f = RbfGrid([-1, -1], [1, 1], [7, 7])
    critic = LstdCritic(f, gamma=0.97, lam=0.3, q=1e-6, mode=mode, cond_warn=1e6)
    s = np.array([0.9, 0.9])
    for _ in range(300):
        s2 = np.clip(s + RNG.normal(scale=0.02, size=2), 0.8, 1.0)
        critic.observe(s, -1.0, s2)
        s = s2
    with pytest.warns(IllConditionedWarning, match="ill conditioned"):
        critic.end_trial()
    exact = np.linalg.cond(critic.A, 1)
    assert critic.cond > 1e6
    if mode == "per_step":
        assert critic.cond == pytest.approx(exact, rel=1e-3)
    else:  # LAPACK estimate: a lower bound, within a small factor
        assert exact / 10 <= critic.cond <= exact * (1 + 1e-6)
    # a well-conditioned case stays silent
    quiet = LstdCritic(f, q=0.5, mode=mode)
    for s, r, s2, term in trajectory(f, 50):
        quiet.observe(s, r, s2, term)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        quiet.end_trial()
    assert 1.0 <= quiet.cond < 1e8


def test_sherman_morrison_breakdown_falls_back_to_pseudo_inverse():
    system = LstdSystem(3, q=1.0, b0=0.0, recursive=True, buffer_rows=4, cond_warn=None)
    e = np.array([1.0, 0.0, 0.0])
    with pytest.warns(IllConditionedWarning, match="singular"):
        system.record(e, -e, 2.0)  # A + e uᵀ = diag(0, 1, 1): 1 + uᵀA⁻¹e = 0
    np.testing.assert_allclose(system.A, np.diag([0.0, 1.0, 1.0]))
    np.testing.assert_allclose(system.theta, np.linalg.pinv(system.A) @ system.b)
    assert np.isfinite(system.B).all()


def test_forgetting_re_adds_prior_share():
    f = RbfGrid([-1, -1], [1, 1], [4, 4])
    trials = [trajectory(f, 40), trajectory(f, 40)]
    for mode in ("per_step", "batched"):
        critic = LstdCritic(f, gamma=0.95, lam=0.4, q=0.01, mode=mode)
        for i, trial in enumerate(trials):
            for s, r, s2, term in trial:
                critic.observe(s, r, s2, term)
            critic.end_trial()
            if i == 0:
                critic.forget(0.7)  # eq 4-10
        theta, A, _ = direct_lstd(f, trials, 0.95, 0.4, 0.01, forget_after=(0, 0.7))
        critic.solve()
        np.testing.assert_allclose(critic.A, A, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(critic.theta, theta, rtol=1e-8, atol=1e-9)


# -- TD(λ) --------------------------------------------------------------------------------
@pytest.mark.parametrize("traces", ["accumulating", "replacing"])
def test_td_lambda_approaches_exact_value_function(traces):
    # one sampled trajectory of the chain, Robbins–Monro steps α_k = α₀ / (1 + k/τ) (eq 6-12)
    rng = np.random.default_rng(0)
    critic = TdCritic(tabular(), alpha=0.1, gamma=GAMMA, lam=0.5, traces=traces)
    phi = tabular()(np.arange(5.0)[:, None])  # one-hot rows
    err0 = np.abs(critic.theta - V_EXACT).max()
    s = 0
    for k in range(30000):
        critic.alpha = 0.1 / (1.0 + k / 1000.0)
        t = int(SUCC[s, rng.integers(4)])
        critic.update(phi[s], R[s], phi[t])
        s = t
        if (k + 1) % 500 == 0:
            critic.end_trial()
    err = np.abs(critic.theta - V_EXACT).max()
    assert err < 0.06 * np.abs(V_EXACT).max()
    assert err < err0 / 15


def test_td_update_follows_eqs_6_15_to_6_17():
    f = tabular()
    critic = TdCritic(f, alpha=0.5, gamma=0.9, lam=0.8, theta0=[1.0, 2.0, 3.0, 4.0, 5.0])
    d1 = critic.observe([0.0], 1.0, [1.0])
    assert d1 == pytest.approx(1.0 + 0.9 * 2.0 - 1.0)
    np.testing.assert_allclose(critic.trace, [1, 0, 0, 0, 0])
    np.testing.assert_allclose(critic.theta, [1 + 0.5 * d1, 2, 3, 4, 5])
    d2 = critic.observe([1.0], 0.0, [4.0], terminal=True)  # V(s') = 0
    assert d2 == pytest.approx(0.0 - 2.0)
    np.testing.assert_allclose(critic.trace, [0.8, 1, 0, 0, 0])  # λ e + φ, no γ
    critic.end_trial()
    np.testing.assert_array_equal(critic.trace, 0.0)
    conv = TdCritic(f, alpha=0.5, gamma=0.9, lam=0.8, trace_decay="gamma_lambda")
    conv.observe([0.0], 1.0, [1.0])
    conv.observe([1.0], 0.0, [2.0])
    np.testing.assert_allclose(conv.trace, [0.72, 1, 0, 0, 0])
    rep = TdCritic(f, alpha=0.5, gamma=0.9, lam=0.8, traces="replacing")
    for _ in range(3):
        rep.observe([0.0], 1.0, [0.0])
    np.testing.assert_allclose(rep.trace, [1, 0, 0, 0, 0])  # accumulating would be 2.44


def test_linear_critic_gradient_is_theta_times_jacobian():
    f = RbfGrid([-1, -1], [1, 1], [6, 6])
    critic = TdCritic(f, theta0=RNG.normal(size=36))
    s = np.array([0.2, -0.4])
    eps = 1e-6
    fd = [(critic.value(s + eps * e) - critic.value(s - eps * e)) / (2 * eps) for e in np.eye(2)]
    np.testing.assert_allclose(critic.gradient(s), fd, atol=1e-7)
    S = RNG.uniform(-1, 1, size=(4, 2))
    v, g = critic.value_and_gradient(S)
    assert v.shape == (4,) and g.shape == (4, 2)
    np.testing.assert_allclose(g[2], critic.gradient(S[2]), atol=1e-14)
    assert isinstance(critic.value(s), float)


def test_td_critic_on_state_action_features_is_sarsa():
    base = RbfGrid([-1, -1], [1, 1], [4, 4])
    f = DiscreteActionFeatures(base, 3)
    critic = TdCritic(f, alpha=0.5, gamma=0.97, lam=0.85, theta0=RNG.normal(size=48))
    theta0 = critic.theta.copy()
    s, s2 = np.array([0.1, 0.2]), np.array([0.3, -0.1])
    q = f.q_values(theta0, s)
    q2 = f.q_values(theta0, s2)
    delta = critic.observe(np.r_[s, 2.0], -1.0, np.r_[s2, 0.0])
    assert delta == pytest.approx(-1.0 + 0.97 * q2[0] - q[2])  # eq 6-10
    changed = np.flatnonzero(critic.theta != theta0)
    assert changed.min() >= 32 and changed.max() < 48  # only the block of action 2
    np.testing.assert_allclose(critic.theta[32:], theta0[32:] + 0.5 * delta * base(s))


# -- LSTD-Q(λ) ----------------------------------------------------------------------------
def test_lstdq_equals_direct_least_squares_solution():
    f = RbfGrid([-1, -1], [1, 1], [3, 3])
    n_w, gamma, lam, q = 4, 0.97, 0.6, 1e-3
    crit = {
        m: LstdQCritic(f, n_w, gamma=gamma, lam=lam, q=q, mode=m) for m in ("per_step", "batched")
    }
    n = f.n_features + n_w
    A, b = q * np.eye(n), np.zeros(n)
    for trial in range(3):
        e = np.zeros(n)
        for s, r, s2, term in trajectory(f, 60, terminal_every=30):
            psi = RNG.normal(size=n_w)
            hat = np.r_[f(s), psi]  # eq 2-58
            tilde = np.r_[np.zeros(f.n_features) if term else f(s2), np.zeros(n_w)]  # 2-59
            e = lam * e + hat  # 2-60
            A = A + np.outer(e, hat - gamma * tilde)  # 2-61
            b = b + e * r  # 2-62
            for c in crit.values():
                c.observe(s, r, s2, term, psi=psi)
        for c in crit.values():
            c.end_trial()
        if trial == 1:  # actor update: forget with the prior re-added (eq 4-10)
            A = 0.9 * A + 0.1 * q * np.eye(n)
            b = 0.9 * b
            for c in crit.values():
                c.forget(0.9)
    sol = np.linalg.solve(A, b)  # eq 2-63
    for c in crit.values():
        c.solve()
        np.testing.assert_allclose(c.theta, sol[: f.n_features], rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(c.w, sol[f.n_features :], rtol=1e-8, atol=1e-10)


def test_lstdq_with_a_prior_of_its_own_on_w_equals_the_direct_solution():
    # A₀ = diag(q I, q_w I) (q_w, the damping of the natural gradient) against a direct
    # solve of eqs 2-58 … 2-63 and 4-10 with that A₀, b₀ ≠ 0 on both blocks
    f = RbfGrid([-1, -1], [1, 1], [3, 3])
    n_w, gamma, lam, q, q_w = 4, 0.97, 0.6, 1e-3, 30.0
    nc = f.n_features
    n = nc + n_w
    b0 = RNG.normal(size=n)
    crit = {
        m: LstdQCritic(f, n_w, gamma=gamma, lam=lam, q=q, q_w=q_w, b0=b0, mode=m)
        for m in ("per_step", "factored", "batched")
    }
    A0 = np.diag(np.r_[np.full(nc, q), np.full(n_w, q_w)])
    for m in ("per_step", "factored"):
        np.testing.assert_allclose(crit[m].w, b0[nc:] / q_w)  # θ₀ = A₀⁻¹ b₀
    A, b = A0.copy(), b0.copy()
    for trial in range(3):
        e = np.zeros(n)
        for s, r, s2, term in trajectory(f, 60, terminal_every=30):
            psi = 20.0 * RNG.normal(size=n_w)  # the arm's scale: ψ ∝ 1/σ, σ = 0.05
            hat = np.r_[f(s), psi]
            tilde = np.r_[np.zeros(nc) if term else f(s2), np.zeros(n_w)]
            e = lam * e + hat
            A = A + np.outer(e, hat - gamma * tilde)
            b = b + e * r
            for c in crit.values():
                c.observe(s, r, s2, term, psi=psi)
        for c in crit.values():
            c.end_trial()
        if trial == 1:
            A, b = 0.9 * A + 0.1 * A0, 0.9 * b
            for c in crit.values():
                c.forget(0.9)
    sol = np.linalg.solve(A, b)
    for c in crit.values():
        c.solve()
        np.testing.assert_allclose(c.theta, sol[:nc], rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(c.w, sol[nc:], rtol=1e-8, atol=1e-10)


def test_lstdq_recovers_the_natural_gradient_of_a_gaussian_bandit():
    # one state, γ = 0, reward -(a - a*)², a ~ N(μ, σ²), ψ = (a - μ)/σ²:
    # natural gradient F⁻¹ ∂J/∂μ = σ² · (-2 (μ - a*)) (eq 2-55)
    mu, a_star, sigma = 0.3, -0.7, 0.5
    f = TriangularGrid(0.0, 1.0, [2])  # φ_c(0) = [1, 0]: a constant state feature
    # the unused second feature keeps A₀'s tiny q on the diagonal: ill conditioned by design
    critic = LstdQCritic(f, 1, gamma=0.0, lam=0.0, q=1e-6, cond_warn=None)
    for a in RNG.normal(mu, sigma, size=20000):
        critic.observe([0.0], -((a - a_star) ** 2), [0.0], psi=[(a - mu) / sigma**2])
    critic.end_trial()
    natural = -2.0 * sigma**2 * (mu - a_star)
    assert critic.w[0] == pytest.approx(natural, rel=0.02)
    assert critic.advantage([1.0]) == pytest.approx(critic.w[0])
    # V(s) = E[r] = -(σ² + (μ - a*)²)
    assert critic.value([0.0]) == pytest.approx(-(sigma**2 + (mu - a_star) ** 2), rel=0.02)


# -- LLR critic ---------------------------------------------------------------------------
def test_llr_critic_value_and_gradient_are_the_local_affine_model():
    critic = LlrCritic(2, capacity=200, k=10, scaling=[1.0, 0.1])
    g, c = np.array([-2.0, 0.3]), 1.5
    for s in RNG.uniform(-1, 1, size=(100, 2)):
        critic.model.add(s, [g @ s + c])
    s = np.array([0.1, 0.2])
    assert critic.value(s) == pytest.approx(g @ s + c, abs=1e-10)
    np.testing.assert_allclose(critic.gradient(s), g, atol=1e-10)  # β_s (eq 6-30)
    v, grad = critic.value_and_gradient(np.stack([s, -s]))
    assert v.shape == (2,) and grad.shape == (2, 2)
    # the single-state paths (no batch lists) give the batch's numbers exactly
    assert critic.value(s) == v[0] and critic.value(-s) == v[1]
    np.testing.assert_array_equal(critic.gradient(s), grad[0])
    np.testing.assert_array_equal(critic.gradient(np.stack([s, -s])), grad)
    np.testing.assert_array_equal(critic.value(np.stack([s, -s])), v)
    beta_s, beta_b = critic.query(s).blocks
    np.testing.assert_allclose(beta_s[0], g, atol=1e-10)


def test_llr_critic_update_follows_documented_steps():
    critic = LlrCritic(1, capacity=10, k=2, alpha=0.5, gamma=0.9, lam=0.6, initial_value=0.0)
    for x, v in [(0.0, 1.0), (1.0, 2.0), (5.0, 10.0)]:
        critic.model.add([x], [v])
    critic.trace[:3] = [0.0, 0.0, 0.5]
    s, s2, r = 0.5, 4.9, -1.0
    v_s = critic.value([s])  # neighbours 0.0 and 1.0: the line through them
    v_s2 = critic.value([s2])
    assert v_s == pytest.approx(1.5)
    delta = critic.observe([s], r, [s2])
    assert delta == pytest.approx(r + 0.9 * v_s2 - v_s)
    # traces: old ones decay by λ, the two neighbours are set to 1, the new sample gets 1
    np.testing.assert_allclose(critic.trace[:4], [1.0, 1.0, 0.3, 1.0])
    expected = np.array([1.0, 2.0, 10.0, v_s]) + 0.5 * delta * np.array([1.0, 1.0, 0.3, 1.0])
    np.testing.assert_allclose(critic.model.memory.Y[:4, 0], expected)
    # terminal: V(s') = 0, so δ = r - V(s)
    v2 = critic.value([2.0])
    assert critic.observe([2.0], 1.0, [4.0], terminal=True) == pytest.approx(1.0 - v2)


def test_llr_critic_learns_a_chain():
    # deterministic walk x → x + 0.1 on [0, 1], reward -1, terminal past 1:
    # V(x) = -(1 - γ^m) / (1 - γ) with m steps to go
    gamma = 0.9
    critic = LlrCritic(1, capacity=500, k=3, alpha=0.3, gamma=gamma, lam=0.5)
    xs = np.round(np.arange(0.0, 1.01, 0.1), 10)
    for _ in range(150):
        for i, x in enumerate(xs):
            term = i == len(xs) - 1
            critic.observe([x], -1.0, [x + 0.1], terminal=term)
        critic.end_trial()
    m = len(xs) - np.arange(len(xs))
    exact = -(1 - gamma**m) / (1 - gamma)
    learned = critic.value(xs[:, None])
    np.testing.assert_allclose(learned, exact, atol=0.35)
    assert np.corrcoef(learned, exact)[0, 1] > 0.99


# -- validation ---------------------------------------------------------------------------
CRITICS = {
    "td": lambda: TdCritic(RbfGrid([-1, -1], [1, 1], [3, 3])),
    "lstd": lambda: LstdCritic(RbfGrid([-1, -1], [1, 1], [3, 3])),
    "lstd_batched": lambda: LstdCritic(RbfGrid([-1, -1], [1, 1], [3, 3]), mode="batched"),
    "llr": lambda: LlrCritic(2, capacity=20, k=3),
}


@pytest.mark.parametrize("name", list(CRITICS))
@pytest.mark.parametrize(
    "args, message",
    [
        ((np.zeros(3), 0.0, np.zeros(2)), r"s: expected shape \(2,\)"),
        ((np.zeros(2), 0.0, np.zeros((2, 2))), r"s(_next)?: expected shape \(2,\)"),
        ((np.zeros(2), np.nan, np.zeros(2)), "r: expected a finite scalar"),
        ((np.zeros(2), np.ones(2), np.zeros(2)), "r: expected a finite scalar"),
        ((np.array([0.0, np.inf]), 0.0, np.zeros(2)), "s: contains non-finite"),
        ((np.zeros(2), 0.0, np.array([np.nan, 0.0])), "s(_next)?: contains non-finite"),
    ],
)
def test_critics_reject_bad_transitions(name, args, message):
    critic = CRITICS[name]()
    with pytest.raises(ValueError, match=message):
        critic.observe(*args)
    with pytest.raises(ValueError, match=r"s: expected shape \(2,\) or \(B, 2\)"):
        critic.value(np.zeros(5))
    with pytest.raises(ValueError, match="s: contains non-finite"):
        critic.gradient(np.array([np.nan, 0.0]))


def test_feature_level_updates_and_constructors_reject_bad_input():
    f = RbfGrid([-1, -1], [1, 1], [3, 3])
    with pytest.raises(ValueError, match=r"phi: expected shape \(9,\)"):
        LstdCritic(f).update(np.zeros(8), 0.0, np.zeros(9))
    with pytest.raises(ValueError, match="phi_next: contains non-finite"):
        TdCritic(f).update(np.zeros(9), 0.0, np.full(9, np.nan))
    lq = LstdQCritic(f, 2)
    with pytest.raises(ValueError, match=r"psi: expected shape \(2,\)"):
        lq.observe(np.zeros(2), 0.0, np.zeros(2), psi=np.zeros(3))
    with pytest.raises(TypeError):
        lq.observe(np.zeros(2), 0.0, np.zeros(2))  # psi is required
    with pytest.raises(ValueError, match=r"gamma: expected a value in \[0, 1\]"):
        LstdCritic(f, gamma=1.5)
    with pytest.raises(ValueError, match="mode"):
        LstdCritic(f, mode="solve")
    with pytest.raises(ValueError, match="trace_decay"):
        TdCritic(f, trace_decay="gamma")
    with pytest.raises(ValueError, match="traces"):
        TdCritic(f, traces="dutch")
    with pytest.raises(ValueError, match="q: expected a value > 0"):
        LstdCritic(f, q=0.0)
    with pytest.raises(ValueError, match=r"b0: expected a scalar or shape \(9,\)"):
        LstdCritic(f, b0=np.zeros(4))
    with pytest.raises(ValueError, match="features: expected a Features instance"):
        LstdCritic(np.eye(3))
    with pytest.raises(ValueError, match="value_bounds"):
        LlrCritic(2, value_bounds=(1.0, -1.0))


def test_llr_critic_does_not_store_a_state_twice():
    """Repeated visits of one state (a fixed start state) must not fill the neighbourhood
    with copies: the slope of V there would vanish."""
    from lrsel.critics import LlrCritic

    critic = LlrCritic(2, capacity=50, k=5, alpha=0.5, merge_radius=1e-3)
    start = np.array([np.pi, 0.0])
    rng = np.random.default_rng(0)
    for _ in range(10):
        critic.observe(start, -1.0, start + rng.normal(0, 0.3, 2))
    assert critic.model.memory.size == 1  # observe stores s only, and this s only once
    assert critic.value(start) < -1.0  # the one stored value keeps learning (TD targets < 0)


@pytest.mark.parametrize("replacement", ["oldest", "redundancy"])
def test_llr_critic_reuses_its_gradient_fit_only_while_the_memory_is_unchanged(replacement):
    # VGBP asks ∂V/∂s at s, then updates at s: the update may reuse that fit, but only if
    # nothing was written in between; two critics fed the same steps, one of them never
    # reusing (its kept fit dropped before every update), must stay bit-identical
    def make():
        return LlrCritic(2, capacity=60, k=6, alpha=0.3, lam=0.5, replacement=replacement)

    reusing, fresh = make(), make()
    fits = [0, 0]
    for key, c in enumerate((reusing, fresh)):

        def counted(*args, _inner=c.model._fit, _key=key, **kwargs):
            fits[_key] += 1
            return _inner(*args, **kwargs)

        c.model._fit = counted
    rng = np.random.default_rng(3)
    s, steps, written = rng.normal(size=2), 120, 0
    for step in range(steps):
        s_next = s + rng.normal(0, 0.2, 2)
        write = step % 7 == 3  # a write between the gradient and the update
        written += write
        grads = []
        for c in (reusing, fresh):
            grads.append(c.gradient(s))
            if write:
                c.model.add(s + 1.0, [0.5])
            if c is fresh:
                c._kept = None
            c.observe(s, -float(s @ s), s_next)
        assert np.array_equal(*grads)
        s = s_next
    assert np.array_equal(reusing.model.memory.Y, fresh.model.memory.Y)
    assert np.array_equal(reusing.model.memory.X, fresh.model.memory.X)
    assert np.array_equal(reusing.trace, fresh.trace)
    assert fits[1] - fits[0] == steps - written  # V(s) of every unwritten step
