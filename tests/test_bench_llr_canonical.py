"""scripts/bench_llr_canonical.py measures the fit it says: the K nearest by (distance, slot)
and the least-squares fit on them, against an independent computation, ties included."""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from lrsel import kernels
from lrsel.llr import LocalLinearModel

ROOT = Path(__file__).resolve().parent.parent
TAU = 2.0 * np.pi


@pytest.fixture(scope="module")
def bench():
    if not kernels.ENABLED:  # the test extra installs numba; LRSEL_NUMBA=0 switches it off
        pytest.fail("bench_llr_canonical needs numba: install '.[test]', LRSEL_NUMBA unset")
    path = ROOT / "scripts" / "bench_llr_canonical.py"
    spec = importlib.util.spec_from_file_location("bench_llr_canonical", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["bench_llr_canonical"] = module
    spec.loader.exec_module(module)
    return module


def filled_model(rng: np.random.Generator) -> LocalLinearModel:
    """A memory with a periodic input, angles on both sides of ±π and four copies of one
    input (exact distance ties), outputs smooth in the inputs plus noise."""
    w = np.array([1.0, 0.3, 2.0])
    model = LocalLinearModel(3, 2, capacity=300, k=12, scaling=w, replacement="oldest",
                             periods=[TAU, None, None])  # fmt: skip
    X = np.column_stack([rng.uniform(-np.pi, np.pi, 260), rng.normal(size=(260, 2))])
    X[[17, 90, 150, 201]] = X[17]
    Y = np.column_stack([np.sin(X[:, 0]) + X[:, 1], X[:, 2] ** 2]) + 0.01 * rng.normal(
        size=(260, 2)
    )
    for x, y in zip(X, Y, strict=True):
        model.add(x, y)
    return model


def reference(model: LocalLinearModel, x: np.ndarray):
    """(slots sorted by (distance, slot), β, ŷ, residuals), by NumPy alone."""
    mem, K = model.memory, model.k
    Z = mem.X[: mem.size] - x
    Z[:, 0] = (Z[:, 0] + np.pi) % TAU - np.pi
    d = ((Z * mem.scaling) ** 2).sum(axis=1)
    idx = np.lexsort((np.arange(mem.size), d))[:K]
    A = np.hstack([Z[idx], np.ones((K, 1))])
    coef, *_ = np.linalg.lstsq(A, mem.Y[idx], rcond=None)  # an SVD, not dgelsy's QR
    resid = mem.Y[idx] - A @ coef
    return idx, coef.T, coef[-1], resid


def test_canonical_fit_takes_the_nearest_by_distance_then_slot(bench):
    rng = np.random.default_rng(3)
    model = filled_model(rng)
    mem = model.memory
    queries = [mem.X[17] + [0.0, 0.0, 1e-3], np.array([np.pi - 1e-3, 0.1, -0.2]),
               np.array([-np.pi, 0.0, 0.0])] + list(rng.normal(size=(20, 3)))  # fmt: skip
    fits = bench.CanonicalFits()
    for x in queries:
        fit = fits(model, np.asarray(x, dtype=float), residuals=True)
        idx, beta, y, resid = reference(model, x)
        assert fit.status == "lstsq"
        np.testing.assert_array_equal(fit.indices, idx)
        np.testing.assert_allclose(fit.y, y, rtol=1e-10, atol=1e-12)
        slopes = fit.beta[:, :-1]  # β_b = ŷ - β_x x, to rounding of the terms it cancels
        terms = np.abs(fit.y) + np.abs(slopes) @ np.abs(x)
        np.testing.assert_allclose(
            fit.beta[:, -1], fit.y - slopes @ x, rtol=0, atol=1e-14 * terms.max()
        )
        np.testing.assert_allclose(fit.beta[:, :-1], beta[:, :-1], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(fit.residuals, resid, atol=1e-10)
    assert fits.answered == len(queries)
    # the tie: the query next to the four copies takes them by slot, lowest first
    first = fits(model, queries[0], residuals=False)
    assert first.indices[:4].tolist() == [17, 90, 150, 201]


def test_canonical_fit_sets_equal_the_current_fit_away_from_ties(bench):
    """Where no distance ties, the canonical fit uses the neighbours of the current code and
    solves the same least-squares problem (rows in another order)."""
    model = filled_model(np.random.default_rng(5))
    fits = bench.CanonicalFits()
    for x in np.random.default_rng(6).normal(size=(30, 3)):
        now, new = model._fit(x, residuals=True), fits(model, x, residuals=True)
        assert set(now.indices.tolist()) == set(new.indices.tolist())
        np.testing.assert_allclose(new.beta, now.beta, rtol=1e-12, atol=1e-13)


def test_small_and_degenerate_memories_keep_the_current_fit(bench):
    model = LocalLinearModel(2, 1, capacity=50, k=10)
    fits = bench.CanonicalFits()
    assert fits(model, np.zeros(2)).status == "empty"
    for i in range(6):  # fewer samples than K: all of them, the current code's answer
        model.add(np.array([i, 0.5 * i]), np.array([float(i)]))
    assert fits(model, np.zeros(2)).status == fits.original(model, np.zeros(2)).status
    for _ in range(20):  # all on one line: rank deficient, the ridge fallback
        model.add(np.array([1.0, 0.5]), np.array([2.0]))
    assert fits(model, np.array([1.0, 0.5])).status == "ridge"
    assert fits.answered == 0 and fits.passed == 3
