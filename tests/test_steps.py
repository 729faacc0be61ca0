"""Actor step rules (lrsel.steps): the LM limits and rules of chapter 3 (claims C3.1-C3.4)."""

import numpy as np
import pytest

from lrsel.agents.params import resolve
from lrsel.agents.second_order import actor_step_params, make_actor_step
from lrsel.spec import load_spec
from lrsel.steps import (
    EigenvalueStep,
    FixedStep,
    LevenbergMarquardtStep,
    NormalisedStep,
    dias_damping,
    improvement_ratio,
    initial_damping,
    lm_descent_step,
    lm_step,
    more_scaling,
    more_trust_region,
)


def random_definite(n: int, sign: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return sign * (Q * rng.uniform(0.5, 20.0, n)) @ Q.T


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lm_descent_step_tends_to_newton_and_to_a_gradient_step(sign, seed):
    """C3.1, descent form (eqs 3-4, 3-5): κ → 0 gives −H⁻¹J, κ → ∞ gives −J/κ (D = I)."""
    H = random_definite(6, sign, seed)
    J = np.random.default_rng(seed + 10).normal(size=6)
    newton = -np.linalg.solve(H, J)
    errs = [np.linalg.norm(lm_descent_step(J, H, k) - newton) / np.linalg.norm(newton)
            for k in (1e-1, 1e-3, 1e-5, 1e-8)]  # fmt: skip
    if sign > 0:  # H + κI stays nonsingular for every κ ≥ 0 only for SPD H
        assert all(a > b for a, b in zip(errs, errs[1:], strict=False)) and errs[-1] < 1e-7
    grads = [np.linalg.norm(k * lm_descent_step(J, H, k) + J) / np.linalg.norm(J)
             for k in (1e2, 1e4, 1e6, 1e8)]  # fmt: skip
    assert all(a > b for a, b in zip(grads, grads[1:], strict=False)) and grads[-1] < 1e-6


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lm_ascent_step_tends_to_newton_and_to_a_gradient_step(seed):
    """C3.1, ascent form: (κI − H)⁻¹g → −H⁻¹g (H negative definite) and κ·step → g."""
    H = random_definite(5, -1.0, seed)
    g = np.random.default_rng(seed).normal(size=5)
    newton = -np.linalg.solve(H, g)
    assert g @ newton > 0  # an ascent direction
    for k, tol in ((1e-6, 1e-5), (1e-9, 1e-8)):
        assert np.linalg.norm(lm_step(g, H, k) - newton) < tol * np.linalg.norm(newton)
    for k, tol in ((1e5, 1e-3), (1e8, 1e-6)):
        assert np.linalg.norm(k * lm_step(g, H, k) - g) < tol * np.linalg.norm(g)
    # the step is an ascent step for every κ that makes Ĥ = H − κI negative definite
    Hi = random_definite(5, 1.0, seed) + H  # indefinite in general
    lam_max = np.linalg.eigvalsh(Hi)[-1]
    for k in lam_max + np.array([1e-3, 1.0, 100.0]):
        assert g @ lm_step(g, Hi, k) > 0


@pytest.mark.parametrize("seed", [0, 3])
def test_the_lm_component_computes_the_same_step_as_the_formula(seed):
    H = random_definite(4, -1.0, seed) + 0.3 * random_definite(4, 1.0, seed + 1)
    g = np.random.default_rng(seed).normal(size=4)
    for kappa in (0.5, 3.0, 40.0):
        lm = LevenbergMarquardtStep(kappa0=kappa + max(np.linalg.eigvalsh(H)[-1], 0))
        np.testing.assert_allclose(lm.step(g, H), lm_step(g, H, lm.kappa), rtol=1e-10)
    # Moré's diagonal scaling: (κ DDᵀ − H)⁻¹ g with d = |g| (eq 3-6 at the first step)
    lm = LevenbergMarquardtStep(kappa0=50.0, scaling="more")
    np.testing.assert_allclose(lm.step(g, H), lm_step(g, H, 50.0, np.abs(g)), rtol=1e-10)


def test_initial_damping_makes_the_damped_hessian_negative_definite():
    for seed in range(5):
        H = random_definite(6, 1.0, seed) - random_definite(6, 1.0, seed + 7)
        k0 = initial_damping(H)
        assert np.linalg.eigvalsh(H - k0 * np.eye(6))[-1] < 0


@pytest.mark.parametrize(
    "ratio, factor",
    [(-5.0, 2.0), (0.0, 2.0), (0.2, 2.0), (0.25, 2.0), (np.nextafter(0.25, 1), 1.0), (0.5, 1.0),
     (np.nextafter(0.75, 0), 1.0), (0.75, 0.5), (0.9, 0.5), (3.0, 0.5)],
)  # fmt: skip
def test_dias_damping_rule_at_and_around_its_thresholds(ratio, factor):
    """C3.2 (eq 3-11): κ/2 if ϱ ≥ 0.75, 2κ if ϱ ≤ 0.25, κ otherwise."""
    assert dias_damping(3.0, ratio) == 3.0 * factor


@pytest.mark.parametrize(
    "ratio, expected",
    [(-1.0, "shrink"), (np.nextafter(0.25, 0), "shrink"), (0.25, "keep"), (0.5, "keep"),
     (0.75, "keep"), (np.nextafter(0.75, 1), "grow"), (2.0, "grow")],
)  # fmt: skip
def test_more_trust_region_rule_at_and_around_its_thresholds(ratio, expected):
    """C3.3 (eq 3-9): Z ← 2‖DΔx‖ if ϱ > 0.75, a value in [Z/10, Z/2] if ϱ < 0.25, else Z."""
    Z, step = 4.0, 1.5
    new = more_trust_region(Z, ratio, step)
    if expected == "shrink":
        assert Z / 10 <= new <= Z / 2
    elif expected == "keep":
        assert new == Z
    else:
        assert new == 2 * step
    with pytest.raises(ValueError):
        more_trust_region(Z, 0.0, step, shrink=0.6)


def test_trust_region_step_stays_inside_the_region_and_is_newton_when_it_fits():
    H = random_definite(5, -1.0, 4)
    g = np.random.default_rng(4).normal(size=5) * 10
    newton = -np.linalg.solve(H, g)
    lm = LevenbergMarquardtStep(damping="trust-region", radius0=0.3 * np.linalg.norm(newton))
    step = lm.step(g, H)
    assert np.linalg.norm(step) == pytest.approx(lm.radius, rel=1e-9)
    assert g @ step > 0
    # the step solves (κI − H)Δ = g for the κ it found (Moré's multiplier)
    np.testing.assert_allclose((lm.kappa * np.eye(5) - H) @ step, g, rtol=1e-8, atol=1e-10)
    wide = LevenbergMarquardtStep(damping="trust-region", radius0=2 * np.linalg.norm(newton))
    np.testing.assert_allclose(wide.step(g, H), newton, rtol=1e-12)
    # indefinite H: still inside the region and an ascent step
    Hi = H + 2 * random_definite(5, 1.0, 5)
    step = LevenbergMarquardtStep(damping="trust-region", radius0=0.1).step(g, Hi)
    assert np.linalg.norm(step) <= 0.1 * (1 + 1e-9) and g @ step > 0


def test_improvement_ratio_is_one_on_the_quadratic_model():
    H, g = random_definite(3, -1.0, 9), np.array([1.0, -2.0, 0.5])
    step = lm_step(g, H, 2.0)
    f = lambda x: g @ x + 0.5 * x @ H @ x  # noqa: E731 - the model itself
    assert improvement_ratio(f(step) - f(0 * step), g, H, step) == pytest.approx(1.0)
    assert improvement_ratio(1.0, g, H, 0 * step) == -np.inf


@pytest.mark.parametrize("damping", ["dias", "trust-region"])
def test_lm_with_feedback_maximises_a_concave_function(damping):
    """The adapted step on f(x) = −Σ(x_i⁴ + x_i²) − x₀x₁ from far away reaches the maximum 0."""

    def f(x):
        return -np.sum(x**4 + x**2) - x[0] * x[1]

    def grad(x):
        g = -(4 * x**3 + 2 * x)
        g[0] -= x[1]
        g[1] -= x[0]
        return g

    def hess(x):
        H = -np.diag(12 * x**2 + 2)
        H[0, 1] = H[1, 0] = -1.0
        return H

    x = np.array([3.0, -2.0, 1.5])
    lm = LevenbergMarquardtStep(damping=damping, radius0=0.5, retract=True)
    for _ in range(60):
        step = lm.step(grad(x), hess(x))
        if lm.feedback(f(x + step) - f(x)):
            x = x + step
    assert np.linalg.norm(x) < 1e-8


def test_newton_converges_quadratically_near_the_optimum():
    """C3.4: on f = logsumexp(Ax) + ½‖x‖² (strictly convex), e_{k+1}/e_k² stays bounded."""
    A = np.random.default_rng(1).normal(size=(7, 3))

    def grad_hess(x):
        z = A @ x
        p = np.exp(z - z.max())
        p /= p.sum()
        return A.T @ p + x, A.T @ (np.diag(p) - np.outer(p, p)) @ A + np.eye(3)

    x = np.array([1.0, -1.0, 0.5])
    xs = [x]
    for _ in range(8):
        J, H = grad_hess(x)
        x = x + lm_descent_step(J, H, 0.0)
        xs.append(x)
    errs = [np.linalg.norm(v - xs[-1]) for v in xs[:5]]
    ratios = [b / a**2 for a, b in zip(errs, errs[1:], strict=False) if a > 1e-6]
    assert errs[4] < 1e-9 and max(ratios) < 10.0


def test_more_scaling_keeps_the_largest_gradient_entry():
    d = more_scaling(None, np.array([1.0, -3.0, 0.0]))
    assert np.all(d > 0) and d[1] == 3.0
    d = more_scaling(d, np.array([2.0, 0.1, 0.0]))
    np.testing.assert_array_equal(d[:2], [2.0, 3.0])


def test_simple_rules():
    g = np.array([3.0, 4.0])
    np.testing.assert_allclose(FixedStep(0.1).step(g), [0.3, 0.4])
    np.testing.assert_allclose(NormalisedStep(0.5).step(g), [0.3, 0.4])
    np.testing.assert_array_equal(NormalisedStep(0.5).step(0 * g), [0.0, 0.0])
    H = np.array([[-4.0, 0.0], [0.0, 1.0]])
    np.testing.assert_allclose(EigenvalueStep().step(g, H), g / 4.0)


@pytest.mark.parametrize(
    "rule, kind",
    [
        ("fixed", FixedStep),
        ("normalised", NormalisedStep),
        ("lm", LevenbergMarquardtStep),
        ("eig", EigenvalueStep),
    ],
)
def test_an_agent_takes_a_step_rule_by_name(rule, kind):  # fmt: skip
    from lrsel.agents.params import Float

    params = {**actor_step_params(), "alpha_a": Float(0.3, "actor learning rate", 0.0)}
    p = resolve("x", params, load_spec("pendulum-swingup"), {"actor_step": rule})
    step = make_actor_step(p)
    assert isinstance(step, kind) and step.needs_hessian == (rule in ("lm", "eig"))


def test_eigenvalue_step_is_stable_on_a_concave_quadratic():
    """α = 1/|λ_absmax| (LeCun et al. 1993): gradient ascent on ½xᵀHx, H negative definite,
    contracts every eigen-direction (|1 − λ_i/λ_max| < 1), while 2.5/|λ_absmax| diverges."""
    H = random_definite(5, -1.0, 11)
    x = np.ones(5)
    rule = EigenvalueStep()
    norms = []
    for _ in range(200):
        x = x + rule.step(H @ x, H)
        norms.append(np.linalg.norm(x))
    assert all(b <= a for a, b in zip(norms, norms[1:], strict=False)) and norms[-1] < 1e-3
    y = np.ones(5)
    for _ in range(50):
        y = y + 2.5 * rule.step(H @ y, H)
    assert np.linalg.norm(y) > 1e3
