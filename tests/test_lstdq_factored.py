"""The factored per-step LSTD system (LU + Woodbury) against from-scratch solves of A θ = b."""

from __future__ import annotations

import numpy as np
import pytest

from lrsel import kernels
from lrsel.agents.registry import agent_class
from lrsel.critics import FactoredLstdSystem, IllConditionedWarning, LstdQCritic, LstdSystem
from lrsel.features import RbfGrid

RTOL = 1e-10


def rel_err(x: np.ndarray, ref: np.ndarray) -> float:
    return float(np.linalg.norm(x - ref) / np.linalg.norm(ref))


class Reference:
    """A and b kept as dense arrays, θ by np.linalg.solve (eqs 2-33 to 2-35, 2-64, 4-10)."""

    def __init__(self, n: int, q: float, b0: float = 0.0) -> None:
        self.q = q
        self.A = q * np.eye(n)
        self.b = np.full(n, b0)

    def record(self, e, u, r):
        self.A += np.outer(e, u)
        self.b += r * e

    def forget(self, eta, restore_prior):
        self.A *= eta
        if restore_prior:
            self.A += (1.0 - eta) * self.q * np.eye(self.A.shape[0])
        self.b *= eta

    def theta(self):
        return np.linalg.solve(self.A, self.b)


def random_step(rng, n):
    # diagonally dominant increments (u ≈ e plus noise) keep A well conditioned, so that a
    # 1e-10 comparison with np.linalg.solve tests the algorithm and not the conditioning
    e = rng.normal(size=n)
    u = e + 0.3 * rng.normal(size=n)
    return e, u, float(rng.normal())


@pytest.mark.parametrize("numba", [True, False])
@pytest.mark.parametrize("cap", [1, 4, 32])
def test_random_sequences_match_a_fresh_solve_after_every_operation(numba, cap, monkeypatch):
    monkeypatch.setattr(kernels, "ENABLED", numba and kernels.ENABLED)
    rng = np.random.default_rng(cap)
    n, q = 24, 0.5
    sys, ref = FactoredLstdSystem(n, q, 0.0, None, cap=cap), Reference(n, q)
    woodbury_steps = max_m = 0
    for k in range(600):
        c = rng.random()
        if c < 0.08:
            eta, restore = rng.uniform(0.6, 1.0), bool(rng.random() < 0.5)
            before = sys.refactorisations
            sys.forget(eta, restore)
            ref.forget(eta, restore)
            assert sys.refactorisations == before + int(restore)
        elif c < 0.1:
            sys.end_trial(1, 1)
        elif c < 0.11:
            np.testing.assert_allclose(sys.solve(), ref.theta(), rtol=RTOL)
        else:
            e, u, r = random_step(rng, n)
            theta_before = sys.theta.copy()
            before = sys.refactorisations
            delta = sys.record(e, u, r)
            assert delta == pytest.approx(r - u @ theta_before, rel=1e-13, abs=1e-13)
            ref.record(e, u, r)
            woodbury_steps += sys.refactorisations == before
            max_m = max(max_m, sys._m)
        assert rel_err(sys.theta, ref.theta()) < RTOL, k
        np.testing.assert_allclose(sys.b, ref.b, rtol=1e-13, atol=1e-13)
    assert max_m == cap - 1  # the cap was reached (m never exceeds it)
    if cap > 1:
        assert woodbury_steps > 200  # most steps were Woodbury updates, not refactorisations
    sys.flush()
    np.testing.assert_allclose(sys.A, ref.A, rtol=1e-12, atol=1e-12)


def test_forget_without_prior_keeps_theta_and_the_factors():
    rng = np.random.default_rng(3)
    n, q = 16, 0.5
    sys, ref = FactoredLstdSystem(n, q, 0.0, None, cap=9), Reference(n, q)
    for _ in range(5):
        args = random_step(rng, n)
        sys.record(*args)
        ref.record(*args)
    theta, refacts = sys.theta.copy(), sys.refactorisations
    sys.forget(0.7, restore_prior=False)  # eq 2-64: θ = (ηA)⁻¹ ηb = A⁻¹ b
    ref.forget(0.7, False)
    np.testing.assert_array_equal(sys.theta, theta)
    assert sys.refactorisations == refacts
    for _ in range(3):  # Woodbury steps on the scaled factors
        args = random_step(rng, n)
        sys.record(*args)
        ref.record(*args)
        assert rel_err(sys.theta, ref.theta()) < RTOL
    assert sys.refactorisations == refacts
    assert sys.cond == 1.0
    est = sys.condition_number()
    exact = np.linalg.cond(ref.A, 1)
    assert exact / 3 <= est <= exact * (1 + 1e-10)


def test_forget_right_after_a_refactorisation():
    rng = np.random.default_rng(4)
    n, q = 12, 0.3
    sys, ref = FactoredLstdSystem(n, q, 0.0, None, cap=3), Reference(n, q)
    for restore in (True, False, False, True):
        for _ in range(3):  # the third step hits the cap: m = 0 after it
            args = random_step(rng, n)
            sys.record(*args)
            ref.record(*args)
        assert sys._m == 0
        sys.forget(0.8, restore)
        ref.forget(0.8, restore)
        assert rel_err(sys.theta, ref.theta()) < RTOL
        sys.forget(0.9, restore)  # and a second discount right after the first
        ref.forget(0.9, restore)
        assert rel_err(sys.theta, ref.theta()) < RTOL
    sys.flush()
    np.testing.assert_allclose(sys.A, ref.A, rtol=1e-12, atol=1e-12)


def test_exactly_singular_A_falls_back_to_the_pseudo_inverse_and_recovers():
    sys = FactoredLstdSystem(2, 1.0, 0.0, None, cap=8)
    sys.record(np.array([0.0, 1.0]), np.array([0.0, 1.0]), 2.0)  # A = diag(1, 2)
    np.testing.assert_allclose(sys.theta, [0.0, 1.0], rtol=1e-15)
    # A = diag(0, 2): 1 + uᵀA⁻¹e = 0, the capacitance (and A) are exactly singular
    with pytest.warns(IllConditionedWarning, match="singular"):
        sys.record(np.array([1.0, 0.0]), np.array([-1.0, 0.0]), 3.0)
    A, b = np.diag([0.0, 2.0]), np.array([3.0, 2.0])
    np.testing.assert_allclose(sys.theta, np.linalg.pinv(A) @ b, rtol=1e-14)
    with pytest.warns(IllConditionedWarning, match="singular"):
        assert sys.condition_number() == np.inf
    # a further step makes A = diag(0.5, 2) regular again: exact solution, no warning
    with np.errstate(all="raise"):
        sys.record(np.array([1.0, 0.0]), np.array([0.5, 0.0]), 1.0)
    np.testing.assert_allclose(sys.theta, [4.0 / 0.5, 1.0], rtol=1e-14)
    sys.record(np.array([0.0, 1.0]), np.array([0.0, 2.0]), 0.0)  # Woodbury again
    np.testing.assert_allclose(sys.theta, [8.0, 0.5], rtol=1e-14)


def test_nearly_singular_capacitance_refactorises():
    n = 6
    sys = FactoredLstdSystem(n, 1.0, 0.0, None, cap=8)
    sys.record(np.eye(n)[0], np.full(n, 0.1), 1.0)
    before = sys.refactorisations
    # A₀ + e₁u₁ᵀ + e₂u₂ᵀ with 1 + u₂ᵀA₁⁻¹e₂ = 1e-10: C has rcond ≈ 1e-10 < 1e-8
    A1 = np.eye(n) + np.outer(np.eye(n)[0], np.full(n, 0.1))
    e2 = np.eye(n)[1]
    z = np.linalg.solve(A1, e2)
    u2 = np.eye(n)[1] * (-(1 - 1e-10) / z[1])
    sys.record(e2, u2, 1.0)
    assert sys.refactorisations == before + 1
    A2 = A1 + np.outer(e2, u2)
    b = np.eye(n)[0] + e2
    np.testing.assert_allclose(A2 @ sys.theta, b, rtol=0, atol=1e-12 * np.abs(sys.theta).max())


def test_set_prior_and_reset():
    rng = np.random.default_rng(5)
    n = 10
    sys = FactoredLstdSystem(n, 0.5, 0.2, None, cap=6)
    steps = [random_step(rng, n) for _ in range(4)]
    for args in steps:
        sys.record(*args)
    sys.set_prior(2.0)
    ref = Reference(n, 2.0, 0.2)
    for args in steps:
        ref.record(*args)
    assert rel_err(sys.theta, ref.theta()) < RTOL
    sys.reset()
    np.testing.assert_array_equal(sys.theta, np.full(n, 0.2 / 2.0))
    args = random_step(rng, n)
    sys.record(*args)
    ref = Reference(n, 2.0, 0.2)
    ref.record(*args)
    assert rel_err(sys.theta, ref.theta()) < RTOL


def lstdq_data(f, n_w, trials, steps, rng):
    """Transitions (s, r, s', terminal, ψ) per trial; the last step of each trial terminal."""
    out = []
    for _ in range(trials):
        s = rng.uniform(-1, 1, size=2)
        trial = []
        for k in range(steps):
            s2 = np.clip(s + 0.2 * rng.normal(size=2), -1, 1)
            trial.append((s, float(rng.normal()), s2, k == steps - 1, rng.normal(size=n_w)))
            s = s2
        out.append(trial)
    return out


def test_lstdq_factored_equals_the_equations_and_the_recursive_mode():
    f = RbfGrid([-1, -1], [1, 1], [4, 4])
    n_w, gamma, lam, q = 5, 0.97, 0.6, 0.1
    n = f.n_features + n_w
    rng = np.random.default_rng(6)
    fac = LstdQCritic(f, n_w, gamma, lam, q, mode="factored", cond_warn=None, cap=16)
    rec = LstdQCritic(f, n_w, gamma, lam, q, mode="per_step", cond_warn=None)
    A, b = q * np.eye(n), np.zeros(n)
    for trial in lstdq_data(f, n_w, 4, 40, rng):
        e = np.zeros(n)
        for k, (s, r, s2, term, psi) in enumerate(trial):
            hat = np.r_[f(s), psi]  # eq 2-58
            tilde = np.r_[np.zeros(f.n_features) if term else f(s2), np.zeros(n_w)]  # 2-59
            e = lam * e + hat  # 2-60
            A += np.outer(e, hat - gamma * tilde)  # 2-61
            b += e * r  # 2-62
            d_fac = fac.observe(s, r, s2, term, psi=psi)
            d_rec = rec.observe(s, r, s2, term, psi=psi)
            assert d_fac == pytest.approx(d_rec, rel=1e-8, abs=1e-10)
            sol = np.linalg.solve(A, b)  # eq 2-63
            assert rel_err(np.r_[fac.theta, fac.w], sol) < RTOL
            if k % 7 == 3:  # an actor update: eq 4-10 (VAC) or eq 2-64
                restore = bool(k % 2)
                for c in (fac, rec):
                    c.forget(0.9, restore_prior=restore)
                A = 0.9 * A + (0.1 * q * np.eye(n) if restore else 0.0)
                b *= 0.9
                e *= 0.9
                assert rel_err(np.r_[fac.theta, fac.w], np.linalg.solve(A, b)) < RTOL
                np.testing.assert_allclose(fac.trace, e, rtol=1e-13, atol=1e-14)
        for c in (fac, rec):
            c.end_trial()
        assert rel_err(np.r_[fac.theta, fac.w], np.linalg.solve(A, b)) < RTOL
        exact = np.linalg.cond(A, 1)
        assert exact / 3 <= fac.cond <= exact * (1 + 1e-10)
        assert rec.cond == pytest.approx(exact, rel=1e-6)
        np.testing.assert_allclose(rec.w, fac.w, rtol=1e-6)


def test_the_lstdq_actor_critics_use_the_factored_system_and_sac_does_not():
    from lrsel.spec import load_spec

    spec = load_spec("pendulum-swingup")
    for name in ("vac-lstd", "nac-lstd"):
        agent = agent_class(name).build(spec, {}, rng=0)
        assert type(agent.critic.system) is FactoredLstdSystem
    agent = agent_class("sac").build(spec, {"critic": "lstd"}, rng=0)
    assert type(agent.critic.system) is LstdSystem and agent.critic.system.recursive
