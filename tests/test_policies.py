"""The Gaussian and ε-greedy policies against finite differences, sampling and closed forms."""

import numpy as np
import pytest

from lrsel.features import RbfGrid
from lrsel.features.base import grid_states
from lrsel.policies import EpsilonGreedy, GaussianPolicy


def policy(action_dim: int, seed: int = 0) -> GaussianPolicy:
    f = RbfGrid([-np.pi, -5.0], [np.pi, 5.0], [4, 3])
    rng = np.random.default_rng(seed)
    sigma = [0.7, 1.3][:action_dim]
    return GaussianPolicy(f, action_dim, sigma, theta0=rng.normal(size=action_dim * 12))


@pytest.mark.parametrize("m", [1, 2])
def test_score_is_the_gradient_of_the_log_density(m):
    pi = policy(m)
    s, a = np.array([0.4, -1.2]), np.array([0.3, -2.0][:m])
    psi = pi.score(s, a)
    h = 1e-6
    base = pi.params.copy()

    def log_prob_at(i: int, step: float) -> float:
        p = base.copy()
        p[i] += step
        pi.params = p
        return pi.log_prob(s, a)

    fd = np.array([(log_prob_at(i, h) - log_prob_at(i, -h)) / (2 * h) for i in range(len(base))])
    pi.params = base
    np.testing.assert_allclose(psi, fd, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("m", [1, 2])
def test_log_hessian_is_the_derivative_of_the_score(m):
    pi = policy(m)
    s, a = np.array([-2.0, 3.0]), np.array([1.0, 0.5][:m])
    H = pi.log_hessian(s)
    h = 1e-6
    base = pi.params.copy()
    fd = np.empty((pi.n_params, pi.n_params))
    for i in range(pi.n_params):
        p = base.copy()
        p[i] += h
        pi.params = p
        up = pi.score(s, a)
        p[i] -= 2 * h
        pi.params = p
        fd[:, i] = (up - pi.score(s, a)) / (2 * h)
    pi.params = base
    np.testing.assert_allclose(H, fd, rtol=1e-6, atol=1e-8)
    assert np.allclose(H, H.T) and np.all(np.linalg.eigvalsh(H) <= 1e-12)


def test_fisher_term_is_the_expected_outer_product_of_scores():
    pi = policy(2)
    s = np.array([0.1, 0.2])
    phi, mu = pi.phi(s), pi.mean(s)
    rng = np.random.default_rng(3)
    A = mu + pi.sigma * rng.standard_normal((200_000, 2))
    Psi = np.stack([pi.score_from(phi, a, mu) for a in A[:20_000]])
    F = pi.fisher_term(phi)
    # per entry, the Monte Carlo mean of ψψᵀ is within 5 standard errors of F
    prods = Psi[:, :, None] * Psi[:, None, :]
    se = prods.std(axis=0) / np.sqrt(len(Psi))
    assert np.all(np.abs(prods.mean(axis=0) - F) <= 5 * se + 1e-12)
    # the unclipped samples have mean μ and std σ
    np.testing.assert_allclose(A.mean(axis=0), mu, atol=5 * pi.sigma.max() / np.sqrt(len(A)))


def test_sampling_is_unclipped_and_reproducible():
    pi = policy(1)
    pi.params = np.full(pi.n_params, 100.0)  # a mean far outside any action box
    a1 = pi.sample(np.zeros(2), np.random.default_rng(7))
    a2 = pi.sample(np.zeros(2), np.random.default_rng(7))
    assert a1 == a2 and a1[0] > 50.0


def test_params_is_a_view_in_score_order_and_the_grid_mean_matches():
    pi = policy(2)
    pi.params[:] = 0.0
    pi.params[12 + 5] = 2.0  # second action's weight on feature 5
    s = np.array([0.3, -0.4])
    np.testing.assert_allclose(pi.mean(s), [0.0, 2.0 * pi.phi(s)[5]])
    axes = [np.linspace(-3, 3, 5), np.linspace(-4, 4, 3)]
    S, shape = grid_states(axes, 2)
    np.testing.assert_allclose(pi.mean_on_grid(axes), pi.mean(S).reshape(*shape, 2), rtol=1e-12)


def test_epsilon_greedy_frequencies_match_its_probabilities():
    eg = EpsilonGreedy(3, 0.3)
    q = np.array([1.0, 5.0, 5.0])  # a tie between actions 1 and 2
    p = eg.probabilities(q)
    np.testing.assert_allclose(p, [0.1, 0.45, 0.45])
    rng = np.random.default_rng(11)
    n = 60_000
    counts = np.bincount([eg.choose(q, rng) for _ in range(n)], minlength=3) / n
    assert np.all(np.abs(counts - p) < 5 * np.sqrt(p * (1 - p) / n))
    assert eg.greedy(q) == 1
    eg.epsilon = 0.0
    assert {eg.choose(np.array([0.0, 2.0, 1.0]), rng) for _ in range(50)} == {1}


def test_epsilon_greedy_choice_matches_the_numpy_rule_with_the_same_draws():
    # the unique-maximum shortcut must choose what np.flatnonzero(q == max) does, and use
    # the random stream the same way (ties, ±0, ±inf, NaN-free vectors; 3 actions)
    from lrsel.policies import EpsilonGreedy

    gen = np.random.default_rng(7)
    Q = gen.integers(-2, 3, size=(5000, 3)).astype(float)
    Q[::7, 1] = -0.0
    Q[::11, 2] = np.inf
    Q[::13] = [-np.inf, -np.inf, 0.5]
    policy = EpsilonGreedy(3, 0.2)
    r1, r2 = np.random.default_rng(3), np.random.default_rng(3)
    for q in Q:
        got = policy.choose(q, r1)
        if r2.random() < 0.2:
            want = int(r2.integers(3))
        else:
            best = np.flatnonzero(q == np.max(q))
            want = int(best[0] if best.size == 1 else r2.choice(best))
        assert got == want
    assert r1.random() == r2.random()  # the streams are still in step
