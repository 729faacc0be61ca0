"""Feature maps: RBF grid properties, Jacobians, batching, other bases, input validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lrsel.features import (
    DiscreteActionFeatures,
    FourierBasis,
    PolynomialBasis,
    RbfGrid,
    TriangularGrid,
)

RNG = np.random.default_rng(20240601)

PENDULUM = dict(low=[-math.pi, -25.0], high=[math.pi, 25.0], count=[20, 20])
ARM = dict(low=[-1.2, -0.8, -1.2, -0.8], high=[1.2, 0.8, 1.2, 0.8], count=[5, 3, 5, 3])


def naive_rbf(f: RbfGrid, s: np.ndarray) -> np.ndarray:
    """Eq 6-24/6-25 with one exponential per centre (independent of the separable code)."""
    C = f.centres
    bar = np.exp(-0.5 * (((s - C) ** 2) / f.variance).sum(axis=1))
    return bar / bar.sum()


def central_difference(fun, s: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    cols = [(fun(s + eps * e) - fun(s - eps * e)) / (2 * eps) for e in np.eye(s.size)]
    return np.stack(cols, axis=-1)


def states_in(low, high, size):
    low, high = np.asarray(low), np.asarray(high)
    return RNG.uniform(low - 0.2 * (high - low), high + 0.2 * (high - low), size=(size, low.size))


ALL_BASES = [
    RbfGrid(**PENDULUM),
    RbfGrid(**ARM),
    RbfGrid(**PENDULUM, periodic=[True, False]),
    TriangularGrid(**ARM),
    TriangularGrid(**PENDULUM, periodic=[True, False]),
    FourierBasis([-1.0, -2.0, 0.0], [1.0, 2.0, 3.0], order=3),
    PolynomialBasis([-1.0, -2.0, 0.0], [1.0, 2.0, 3.0], degree=3),
]


# -- RBF grid -----------------------------------------------------------------------------
def test_rbf_centres_equidistant_with_both_ends():
    f = RbfGrid(**ARM)
    assert f.n_features == 225 and f.dim == 4
    np.testing.assert_allclose(f.grid.axes[1], [-0.8, 0.0, 0.8])
    np.testing.assert_allclose(f.grid.axes[0], np.linspace(-1.2, 1.2, 5))
    # C order: dimension 0 varies slowest
    np.testing.assert_allclose(f.centres[0], [-1.2, -0.8, -1.2, -0.8])
    np.testing.assert_allclose(f.centres[1], [-1.2, -0.8, -1.2, 0.0])


@pytest.mark.parametrize("spec", [PENDULUM, ARM])
def test_rbf_partition_of_unity_and_matches_per_centre_formula(spec):
    f = RbfGrid(**spec)
    S = states_in(spec["low"], spec["high"], 50)
    phi = f(S)
    np.testing.assert_allclose(phi.sum(axis=1), 1.0, rtol=0, atol=1e-12)
    assert (phi >= 0).all()
    for s, p in zip(S, phi, strict=True):
        np.testing.assert_allclose(p, naive_rbf(f, s), rtol=1e-10, atol=1e-15)


@pytest.mark.parametrize("spec", [PENDULUM, ARM])
def test_rbf_half_height_at_neighbour_centres(spec):
    f = RbfGrid(**spec)
    c = f.centres[np.ravel_multi_index(tuple(f.grid.count // 2), f.grid.count)]  # interior
    bar = f.unnormalised(c)
    i0 = int(np.argmax(bar))
    assert bar[i0] == pytest.approx(1.0)
    for j in range(f.dim):
        for sign in (-1, 1):
            nb = c.copy()
            nb[j] += sign * f.grid.spacing[j]
            k = int(np.argmin(np.abs(f.centres - nb).sum(axis=1)))
            assert bar[k] == pytest.approx(0.5, rel=1e-12)
    # the width: b = Δ² / (2 ln 2) per dimension
    np.testing.assert_allclose(f.variance, f.grid.spacing**2 / (2 * math.log(2)))


def test_rbf_neighbour_height_parameter():
    f = RbfGrid(0.0, 1.0, [3], neighbour_height=0.25)
    assert f.unnormalised(np.array([0.5]))[0] == pytest.approx(0.25)


@pytest.mark.parametrize("f", ALL_BASES, ids=lambda f: repr(f))
def test_jacobian_matches_central_differences(f):
    if isinstance(f, TriangularGrid):
        # piecewise linear: stay off the kinks so the central difference is exact
        low, high = f.grid.low, f.grid.high
        S = low + (high - low) * (0.05 + 0.9 * RNG.random((20, f.dim)))
        kink = np.abs(((S - low) / f.grid.spacing) % 1.0 - 0.5) > 0.499
        S = S[~kink.any(axis=1)]
        tol = 1e-6
    else:
        S = RNG.uniform(-1.0, 1.0, size=(20, f.dim))
        tol = 1e-6
    for s in S:
        J = f.jacobian(s)
        assert J.shape == (f.n_features, f.dim)
        np.testing.assert_allclose(J, central_difference(f, s), rtol=0, atol=tol)


def test_rbf_jacobian_equals_eq_6_32_per_centre():
    f = RbfGrid(**ARM)
    s = np.array([0.3, -0.2, -0.7, 0.5])
    phi = naive_rbf(f, s)
    Binv_d = (s - f.centres) / f.variance  # B⁻¹(s - c_i), (n, d)
    bar = np.exp(-0.5 * ((s - f.centres) ** 2 / f.variance).sum(axis=1))
    dbar = -bar[:, None] * Binv_d
    expected = -phi[:, None] * (Binv_d + dbar.sum(axis=0) / bar.sum())
    np.testing.assert_allclose(f.jacobian(s), expected, rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("f", ALL_BASES, ids=lambda f: repr(f))
def test_batch_equals_per_state(f):
    S = RNG.uniform(-1.5, 1.5, size=(7, f.dim))
    phi, jac = f.phi_and_jacobian(S)
    assert phi.shape == (7, f.n_features) and jac.shape == (7, f.n_features, f.dim)
    np.testing.assert_allclose(f(S), phi, rtol=0, atol=1e-15)
    for b, s in enumerate(S):
        # equal up to rounding (a matrix product may be blocked differently for B rows)
        np.testing.assert_allclose(phi[b], f(s), rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(jac[b], f.jacobian(s), rtol=1e-13, atol=1e-14)


def test_rbf_far_outside_grid_is_finite_and_normalised():
    f = RbfGrid(**PENDULUM)
    s = np.array([1e4, -1e5])
    phi, jac = f.phi_and_jacobian(s)
    assert np.isfinite(phi).all() and np.isfinite(jac).all()
    assert phi.sum() == pytest.approx(1.0)
    assert phi[f.n_features - 20] == pytest.approx(1.0)  # nearest corner: θ max, ω min


def test_rbf_periodic_wraps_the_angle():
    f = RbfGrid(**PENDULUM, periodic=[True, False])
    assert f.grid.axes[0][-1] < math.pi  # high is the same point as low: not repeated
    a = f(np.array([math.pi - 0.05, 3.0]))
    b = f(np.array([-math.pi - 0.05, 3.0]))
    np.testing.assert_allclose(a, b, atol=1e-12)
    # the default (thesis) grid does not wrap
    g = RbfGrid(**PENDULUM)
    assert (
        np.abs(g(np.array([math.pi - 0.05, 3.0])) - g(np.array([-math.pi + 0.05, 3.0]))).max() > 0.1
    )


@pytest.mark.parametrize("f", [RbfGrid(**PENDULUM), TriangularGrid(**ARM), RbfGrid(**ARM)])
def test_grid_evaluate_equals_pointwise_values_and_gradients(f):
    theta = RNG.normal(size=f.n_features)
    axes = [np.linspace(-1.0, 1.0, 9), np.linspace(-0.5, 0.7, 6)] + [0.25] * (f.dim - 2)
    V = f.grid_evaluate(theta, axes)
    pts = np.stack(np.meshgrid(*[np.atleast_1d(a) for a in axes], indexing="ij"), -1)
    pts = pts.reshape(-1, f.dim)
    np.testing.assert_allclose(V.ravel(), f(pts) @ theta, atol=1e-12)
    dV = f.grid_evaluate(theta, axes, derivative=1)
    grad = np.einsum("bnd,n->bd", f.jacobian(pts), theta)[:, 1]
    np.testing.assert_allclose(dV.ravel(), grad, atol=1e-12)


# -- other bases --------------------------------------------------------------------------
def test_triangular_partition_of_unity_and_interpolation():
    f = TriangularGrid(**ARM)
    S = states_in(ARM["low"], ARM["high"], 100)  # includes states outside the grid
    np.testing.assert_allclose(f(S).sum(axis=1), 1.0, atol=1e-12)
    # multilinear interpolation reproduces an affine function exactly inside the grid
    a, c = RNG.normal(size=4), 0.7
    theta = f.centres @ a + c
    inside = S[(np.abs(S) <= np.array([1.2, 0.8, 1.2, 0.8])).all(axis=1)]
    np.testing.assert_allclose(f(inside) @ theta, inside @ a + c, atol=1e-12)
    # at a centre, only that feature is active
    np.testing.assert_allclose(f(f.centres[17]), np.eye(225)[17], atol=1e-15)


def test_fourier_and_polynomial_values():
    four = FourierBasis([0.0, -1.0], [2.0, 1.0], order=2)
    s = np.array([0.5, 0.25])
    x = np.array([0.25, 0.625])
    expect = [math.cos(math.pi * (c @ x)) for c in four.coefficients]
    np.testing.assert_allclose(four(s), expect, atol=1e-15)
    assert four.n_features == 9 and four(s)[0] == 1.0
    poly = PolynomialBasis([0.0, -1.0], [2.0, 1.0], degree=2)
    assert poly.n_features == 6
    xs = np.array([-0.5, 0.25])  # scaled to [-1, 1]
    expect = [np.prod(xs**p) for p in poly.exponents]
    np.testing.assert_allclose(poly(s), expect, atol=1e-15)
    assert (poly.exponents.sum(axis=1) <= 2).all() and poly(s)[0] == 1.0


def test_discrete_action_features_blocks():
    base = RbfGrid(**PENDULUM)
    f = DiscreteActionFeatures(base, 3)
    s = np.array([0.1, -2.0])
    assert f.n_features == 1200
    phi = f(s, 1)
    np.testing.assert_array_equal(phi[:400], 0.0)
    np.testing.assert_array_equal(phi[800:], 0.0)
    np.testing.assert_allclose(phi[400:800], base(s))
    theta = RNG.normal(size=1200)
    q = f.q_values(theta, s)
    np.testing.assert_allclose(q, [f(s, a) @ theta for a in range(3)])
    S = np.stack([s, -s])
    np.testing.assert_allclose(f(S, np.array([2, 0])), np.stack([f(s, 2), f(-s, 0)]))
    J = f.jacobian(s, 2)
    assert J.shape == (1200, 3)
    np.testing.assert_allclose(J[800:, :2], base.jacobian(s))
    np.testing.assert_array_equal(J[:800], 0.0)
    np.testing.assert_array_equal(J[:, 2], 0.0)  # no dependence on the action entry
    assert f.block(2) == slice(800, 1200)
    # joint input [s; a] (what a linear critic passes): the same features
    assert f.dim == 3
    np.testing.assert_array_equal(f(np.r_[s, 1.0]), phi)
    np.testing.assert_array_equal(f(np.array([[*s, 0.0], [*-s, 2.0]])), f(S, np.array([0, 2])))


# -- validation ---------------------------------------------------------------------------
@pytest.mark.parametrize("f", ALL_BASES, ids=lambda f: repr(f))
@pytest.mark.parametrize(
    "bad, message",
    [
        ("wrong_dim", r"s: expected shape \(\d,\) or \(B, \d\), got shape"),
        ("nan", "s: contains non-finite values"),
        ("inf", "s: contains non-finite values"),
        ("3d", r"s: expected shape"),
        ("text", "s: expected a float array"),
    ],
)
def test_features_reject_bad_states(f, bad, message):
    s = {
        "wrong_dim": np.zeros(f.dim + 1),
        "nan": np.full(f.dim, np.nan),
        "inf": np.r_[np.zeros(f.dim - 1), np.inf],
        "3d": np.zeros((2, 2, f.dim)),
        "text": ["a"] * f.dim,
    }[bad]
    for call in (f, f.jacobian, f.phi_and_jacobian):
        with pytest.raises(ValueError, match=message):
            call(s)


def test_constructors_reject_bad_parameters():
    with pytest.raises(ValueError, match="count: expected integers >= 2"):
        RbfGrid([0, 0], [1, 1], [1, 5])
    with pytest.raises(ValueError, match="high: expected high > low"):
        RbfGrid([0, 0], [1, -1], [3, 3])
    with pytest.raises(ValueError, match=r"high: expected a scalar or shape \(3,\)"):
        TriangularGrid([0, 0, 0], [1, 1], [3, 3, 3])
    with pytest.raises(ValueError, match=r"count: expected integers >= 2 per dimension"):
        TriangularGrid([0, 0, 0], [1, 1, 1], [3, 3])
    with pytest.raises(ValueError, match="neighbour_height"):
        RbfGrid(0, 1, [3], neighbour_height=1.0)
    with pytest.raises(ValueError, match="low: contains non-finite"):
        FourierBasis([np.nan, 0], [1, 1], order=2)
    with pytest.raises(ValueError, match="degree"):
        PolynomialBasis([0, 0], [1, 1], degree=0)
    f = DiscreteActionFeatures(RbfGrid(**PENDULUM), 3)
    with pytest.raises(ValueError, match=r"a: expected action indices in \[0, 3\)"):
        f(np.zeros(2), 3)
    with pytest.raises(ValueError, match=r"a: expected action indices in \[0, 3\)"):
        f(np.array([0.0, 0.0, 1.5]))  # joint input with a non-integral action
    with pytest.raises(ValueError, match="a: expected integer action"):
        f(np.zeros(2), 1.0)
    with pytest.raises(ValueError, match=r"theta: expected shape \(1200,\)"):
        f.q_values(np.zeros(400), np.zeros(2))
    g = RbfGrid(**PENDULUM)
    with pytest.raises(ValueError, match=r"weights: expected shape \(400,\)"):
        g.grid_evaluate(np.zeros(399), [np.zeros(3), np.zeros(3)])
    with pytest.raises(ValueError, match="axes: expected 2 coordinate arrays"):
        g.grid_evaluate(np.zeros(400), [np.zeros(3)])
