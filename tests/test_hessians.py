"""Policy-Hessian estimators (lrsel.hessians) against closed forms (chapter 5, C5.8, F6).

The linear-quadratic problem (feature F6: "a 1-D linear system with quadratic cost and a
linear policy, where the analytic Hessian is computable"):

    s_{k+1} = A s_k + B u_k,   u_k ~ 𝒩(ϑ₁ s_k + ϑ₂, σ²),   r_{k+1} = −q s_{k+1}² − p u_k²,

from a fixed s₀ for K steps, J(ϑ) = E[Σ_k r_{k+1}]. s_k is Gaussian, so J follows from the
means and variances in closed form; its Hessian here is by central differences of that
closed form (independent of the estimators), and the finite-horizon H₂ of eq 5-12,
Σ_k E[V_k(s_k) ∂²ln π(s_k)], from the quadratic V_k of a backward recursion and the
Gaussian moments of s_k.
"""

import numpy as np
import pytest

from lrsel.hessians import H2, Asp, Bfgs, GaussNewton, Hmdp, eigen_summary

A_SYS, B_SYS, SIGMA, Q, P, S0, K = 0.9, 0.5, 0.5, 1.0, 0.1, 1.0, 6
THETA = np.array([-0.4, 0.2])


def moments(theta):
    """(means, variances) of s_0 … s_K under the policy."""
    c, d = A_SYS + B_SYS * theta[0], B_SYS * theta[1]
    mu, v = [S0], [0.0]
    for _ in range(K):
        mu.append(c * mu[-1] + d)
        v.append(c * c * v[-1] + (B_SYS * SIGMA) ** 2)
    return np.array(mu), np.array(v)


def expected_return(theta) -> float:
    mu, v = moments(theta)
    m2 = v + mu**2
    t1, t2 = theta
    u2 = t1 * t1 * m2[:-1] + 2 * t1 * t2 * mu[:-1] + t2 * t2 + SIGMA**2
    return float(-(Q * m2[1:]).sum() - (P * u2).sum())


def fd_gradient_hessian(theta, h=1e-3):
    n = len(theta)
    E = np.eye(n) * h
    g = np.array([(expected_return(theta + e) - expected_return(theta - e)) / (2 * h) for e in E])
    H = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            H[i, j] = (expected_return(theta + E[i] + E[j]) - expected_return(theta + E[i] - E[j])
                       - expected_return(theta - E[i] + E[j])
                       + expected_return(theta - E[i] - E[j])) / (4 * h * h)  # fmt: skip
    return g, H


def finite_horizon_h2(theta) -> np.ndarray:
    """Σ_k E[V_k(s_k) ∂²ln π(s_k)] with V_k(s) = −(a_k s² + b_k s + c_k), ∂²ln π = −φφᵀ/σ²."""
    c, d = A_SYS + B_SYS * theta[0], B_SYS * theta[1]
    t1, t2 = theta
    coef = [(0.0, 0.0, 0.0)]  # V_K = 0
    for _ in range(K):
        a, b, cc = coef[-1]
        qa = Q + a
        const = qa * (d * d + (B_SYS * SIGMA) ** 2) + P * (t2 * t2 + SIGMA**2) + b * d + cc
        coef.append((qa * c * c + P * t1 * t1, 2 * qa * c * d + 2 * P * t1 * t2 + b * c, const))
    coef = coef[::-1]  # coef[k] is V_k
    mu, v = moments(theta)
    H = np.zeros((2, 2))
    for k in range(K):
        m = [1.0, mu[k], mu[k] ** 2 + v[k], mu[k] ** 3 + 3 * mu[k] * v[k],
             mu[k] ** 4 + 6 * mu[k] ** 2 * v[k] + 3 * v[k] ** 2]  # fmt: skip
        a, b, cc = coef[k]
        ev = [a * m[j + 2] + b * m[j + 1] + cc * m[j] for j in range(3)]  # E[(−V) s^j]
        H += np.array([[ev[2], ev[1]], [ev[1], ev[0]]]) / SIGMA**2
    return H


def simulate(n_traj: int, seed: int, hmdp: Hmdp | None = None, h2: H2 | None = None):
    """n_traj trajectories side by side; feeds the estimators; returns the score sums."""
    rng = np.random.default_rng(seed)
    s = np.full(n_traj, S0)
    psis, logh, rewards = [], [], []
    for _ in range(K):
        phi = np.stack([s, np.ones_like(s)], axis=1)
        mu = phi @ THETA
        u = mu + SIGMA * rng.standard_normal(n_traj)
        psi = ((u - mu) / SIGMA**2)[:, None] * phi
        lh = -phi[:, :, None] * phi[:, None, :] / SIGMA**2
        s = A_SYS * s + B_SYS * u
        r = -Q * s * s - P * u * u
        psis.append(psi), logh.append(lh), rewards.append(r)
        if hmdp is not None:
            hmdp.observe(psi, lh, r)
    if h2 is not None:  # weight: the sampled return-to-go, unbiased for Q_k(s_k, a_k)
        togo = np.cumsum(np.array(rewards)[::-1], axis=0)[::-1]
        for k in range(K):
            h2.observe(logh[k], togo[k])
    return psis, rewards


def within_standard_errors(samples: np.ndarray, target: np.ndarray, z: float = 4.5) -> float:
    """Largest |mean − target| in standard errors, over the entries."""
    n = samples.shape[0]
    se = samples.std(axis=0, ddof=1) / np.sqrt(n)
    return float(np.max(np.abs(samples.mean(axis=0) - target) / se))


def test_closed_form_objective_matches_simulation():
    _, rewards = simulate(200_000, 0)
    total = np.sum(rewards, axis=0)
    se = total.std() / np.sqrt(total.size)
    assert abs(total.mean() - expected_return(THETA)) < 4 * se


@pytest.mark.parametrize("discount_new_term", [True, False])
def test_hmdp_converges_to_the_true_policy_hessian(discount_new_term):
    """γ = 1: E[H] = ∇²J/K and E[g] = ∇J/K exactly, so the error shrinks like 1/√N."""
    g_true, H_true = fd_gradient_hessian(THETA)
    errs = []
    for n in (2_000, 32_000):
        est = Hmdp(2, gamma=1.0, discount_new_term=discount_new_term, batch=n)
        simulate(n, seed=n, hmdp=est)
        Hs, gs = est.hessian(), est.gradient()
        assert within_standard_errors(Hs.reshape(n, -1), H_true.ravel() / K) < 4.5
        assert within_standard_errors(gs, g_true / K) < 4.5
        errs.append(np.linalg.norm(Hs.mean(0) - H_true / K) / np.linalg.norm(H_true / K))
    assert errs[1] < 0.1


def test_hmdp_with_discount_weights_later_rewards_less():
    """γ < 1: the printed form (z ← γ(z + ψ)) is γ times Kakade's gradient (z ← γz + ψ)."""
    a, b = Hmdp(2, 0.9, True, batch=50), Hmdp(2, 0.9, False, batch=50)
    simulate(50, 3, hmdp=a)
    simulate(50, 3, hmdp=b)
    np.testing.assert_allclose(a.gradient(), 0.9 * b.gradient(), rtol=1e-12)


def test_h2_converges_to_the_finite_horizon_h2():
    """Eq 5-12 with Q estimated by the return-to-go: E[H2 estimate] = H₂/K."""
    target = finite_horizon_h2(THETA) / K
    for n in (2_000, 32_000):
        est = H2(2, clip_negative=False, batch=n)
        simulate(n, seed=n + 1, h2=est)
        assert within_standard_errors(est.hessian().reshape(n, -1), target.ravel()) < 4.5
    err = np.linalg.norm(est.hessian().mean(0) - target) / np.linalg.norm(target)
    assert err < 0.05
    # negative rewards: H₂ is positive (semi)definite here, and differs from ∇²J
    assert np.all(np.linalg.eigvalsh(target) >= 0)


def test_h2_clips_negative_values_and_is_negative_semidefinite():
    phi = np.array([[1.0, 0.5], [0.2, 1.0], [0.0, 1.0]])
    est = H2(2)
    for f, v in zip(phi, [2.0, -5.0, 1.0], strict=True):
        est.observe(-np.outer(f, f) / SIGMA**2, v)
    expected = -(2.0 * np.outer(phi[0], phi[0]) + np.outer(phi[2], phi[2])) / SIGMA**2 / 3
    np.testing.assert_allclose(est.hessian(), expected)
    assert np.all(np.linalg.eigvalsh(est.hessian()) <= 1e-12)


def test_gauss_newton_converges_to_the_outer_product_of_the_gradient():
    """H̃ = JᵀJ with J the mean gradient estimate → ∇J ∇Jᵀ/K²: rank 1, PSD (eq 5-3)."""
    g_true, H_true = fd_gradient_hessian(THETA)
    est = Hmdp(2, gamma=1.0, batch=40_000)
    simulate(40_000, 11, hmdp=est)
    gn = GaussNewton(2)
    for g in est.gradient():
        gn.observe(g)
    target = np.outer(g_true, g_true) / K**2
    assert np.linalg.norm(gn.hessian() - target) / np.linalg.norm(target) < 0.05
    lam = np.linalg.eigvalsh(gn.hessian())
    assert lam[0] == pytest.approx(0.0, abs=1e-12) and lam[1] > 0
    assert np.linalg.eigvalsh(H_true)[0] < 0  # the true Hessian is not PSD: GN cannot be it


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_bfgs_recovers_the_hessian_of_a_quadratic(sign):
    """Exact gradients and exact line searches along the quasi-Newton direction: after n
    steps H̃ equals the Hessian (sign −1: a concave quadratic, H₀ = −I)."""
    rng = np.random.default_rng(5)
    n = 6
    Qm, _ = np.linalg.qr(rng.normal(size=(n, n)))
    Hq = sign * (Qm * rng.uniform(0.5, 10.0, n)) @ Qm.T
    b = rng.normal(size=n)

    def grad(x):
        return Hq @ x - b

    est = Bfgs(n, h0=sign)
    x = rng.normal(size=n)
    est.observe(x, grad(x))
    for _ in range(n):
        d = -np.linalg.solve(est.hessian(), grad(x))
        t = -(grad(x) @ d) / (d @ Hq @ d)  # exact line search on the quadratic
        x = x + t * d
        est.observe(x, grad(x))
    np.testing.assert_allclose(est.hessian(), Hq, atol=1e-8 * np.abs(Hq).max())
    assert est.updates == n


def test_bfgs_update_satisfies_the_secant_condition_and_skips_flat_steps():
    rng = np.random.default_rng(0)
    est = Bfgs(4)
    for _ in range(5):
        dx, q = rng.normal(size=4), rng.normal(size=4)
        if est.update(dx, q):
            np.testing.assert_allclose(est.hessian() @ dx, q, rtol=1e-9, atol=1e-12)
    assert not est.update(np.zeros(4), np.ones(4)) and est.skipped >= 1


def asp_errors(iterations, feedback, seeds=40, n=5, chi=0.1, noise=0.1):
    """max_i |λ_i − 1| of ASP on y = ½xᵀIx (eq 5-23) with gradient noise, per seed."""
    out = {k: [] for k in iterations}
    for seed in range(seeds):
        rng = np.random.default_rng(seed)
        est = Asp(n, chi, feedback=feedback)
        x = rng.normal(size=n)
        for k in range(1, max(iterations) + 1):
            G = est.perturbation(rng)
            dG = (x + chi * G + noise * rng.standard_normal(n)) - (
                x - chi * G + noise * rng.standard_normal(n)
            )
            est.update(dG, G)
            if k in out:
                out[k].append(np.abs(np.linalg.eigvalsh(est.hessian()) - 1.0).max())
    return {k: np.median(v) for k, v in out.items()}


def test_asp_recovers_the_eigenvalues_of_the_n5_quadratic():
    """C5.8: y = ½xᵀIx, n = 5, gradient noise σ = 0.1, χ = 0.1; tolerance max|λ − 1| < 0.3
    (median over 40 seeds). Plain ASP (eq 5-21) reaches it by 200 iterations (400 gradient
    evaluations); with Spall's feedback by 100 iterations; the error falls like 1/√k."""
    plain = asp_errors((50, 100, 200, 400), feedback=False)
    assert plain[200] < 0.3 and plain[400] < plain[200] < plain[100] < plain[50]
    assert plain[400] == pytest.approx(plain[100] / 2, rel=0.3)  # 1/√k
    fb = asp_errors((100,), feedback=True)
    assert fb[100] < 0.3 and fb[100] < plain[100]


def test_eigen_summary():
    H = np.stack([np.diag([-3.0, 1.0]), np.diag([-1.0, -2.0])])
    s = eigen_summary(H)
    np.testing.assert_array_equal(s["lam_max"], [1.0, -1.0])
    np.testing.assert_array_equal(s["lam_absmax"], [-3.0, -2.0])
    np.testing.assert_array_equal(s["negative_definite"], [False, True])
    np.testing.assert_array_equal(s["cond"], [3.0, 2.0])
