"""Local linear regression: exact affine recovery, neighbour search, fallbacks, memory rules."""

from __future__ import annotations

import numpy as np
import pytest

from lrsel.llr import LocalLinearModel, SampleMemory

RNG = np.random.default_rng(7)


def brute_force_neighbours(X: np.ndarray, q: np.ndarray, w: np.ndarray, k: int) -> set[int]:
    d = [float(np.sum((w * (x - q)) ** 2)) for x in X]  # Python loop: the independent reference
    return set(np.argsort(d, kind="stable")[:k].tolist())


def test_exact_recovery_of_affine_process_model_with_blocks():
    # s' = β_s s + β_a a + β_b, s ∈ R², a ∈ R¹ (eq 6-29)
    beta_s = np.array([[1.0, 0.03], [-0.4, 0.9]])
    beta_a = np.array([[0.002], [0.15]])
    beta_b = np.array([0.01, -0.2])
    model = LocalLinearModel(3, 2, capacity=300, k=30, scaling=[1, 0.1, 1], input_blocks=(2, 1))
    for _ in range(250):
        s, a = RNG.normal(size=2), RNG.normal(size=1)
        model.add(np.r_[s, a], beta_s @ s + beta_a @ a + beta_b)
    q = np.array([0.3, -1.0, 0.5])
    fit = model.query(q)
    assert fit.status == "lstsq" and fit.indices.size == 30
    bs, ba, bb = fit.blocks
    assert bs.shape == (2, 2) and ba.shape == (2, 1) and bb.shape == (2,)
    np.testing.assert_allclose(bs, beta_s, atol=1e-12)
    np.testing.assert_allclose(ba, beta_a, atol=1e-12)
    np.testing.assert_allclose(bb, beta_b, atol=1e-12)
    np.testing.assert_allclose(fit.y, beta_s @ q[:2] + beta_a @ q[2:] + beta_b, atol=1e-12)
    np.testing.assert_allclose(fit.beta, np.hstack([beta_s, beta_a, beta_b[:, None]]), atol=1e-12)
    np.testing.assert_allclose(model.predict(np.stack([q, -q]))[0], fit.y)


def test_neighbours_match_a_python_loop_over_the_memory():
    w = np.array([1.0, 0.05, 1.0, 0.05, 5.0, 5.0])  # Table 6-4 scaling
    mem = SampleMemory(5000, 6, 4, scaling=w, replacement="oldest")
    X = RNG.normal(size=(5000, 6))
    for x in X:
        mem.add(x, x[:4])
    for _ in range(5):
        q = RNG.normal(size=6)
        got = set(mem.nearest(q, 80).tolist())
        assert got == brute_force_neighbours(X, q, w, 80)


def test_local_fit_matches_independent_least_squares():
    model = LocalLinearModel(2, 1, capacity=400, k=12, scaling=[1.0, 0.2])
    X = RNG.uniform(-1, 1, size=(400, 2))
    Y = np.sin(3 * X[:, :1]) + X[:, 1:] ** 2
    for x, y in zip(X, Y, strict=True):
        model.add(x, y)
    q = np.array([0.1, 0.4])
    fit = model.query(q)
    idx = sorted(brute_force_neighbours(model.memory.X, q, np.array([1.0, 0.2]), 12))
    A = np.hstack([model.memory.X[idx], np.ones((12, 1))])
    coef = np.linalg.pinv(A) @ model.memory.Y[idx]  # eq 6-22, independent route
    np.testing.assert_allclose(fit.beta, coef.T, atol=1e-10)
    np.testing.assert_allclose(fit.y, coef.T @ np.r_[q, 1.0], atol=1e-10)
    # neighbour residuals (the redundancy score input), in the order of fit.indices
    fit_r = model.query(q, residuals=True)
    Xn, Yn = model.memory.X[fit_r.indices], model.memory.Y[fit_r.indices]
    np.testing.assert_allclose(fit_r.residuals, Yn - Xn @ coef[:2] - coef[2], atol=1e-10)


def test_empty_memory_returns_documented_default():
    model = LocalLinearModel(2, 2, capacity=10, k=5, empty_output=[1.0, -2.0])
    fit = model.query(np.zeros(2))
    assert fit.status == "empty"
    np.testing.assert_array_equal(fit.y, [1.0, -2.0])
    np.testing.assert_array_equal(fit.beta[:, :2], 0.0)


def test_fewer_samples_than_k_and_than_parameters_use_ridge_without_nan():
    model = LocalLinearModel(3, 1, capacity=50, k=20)
    model.add([0.0, 0.0, 0.0], [1.0])
    fit = model.query(np.array([1.0, 2.0, 3.0]))
    assert fit.status == "ridge" and fit.indices.size == 1
    np.testing.assert_allclose(fit.y, [1.0])  # one sample: constant model
    np.testing.assert_allclose(fit.beta[:, :3], 0.0, atol=1e-12)
    # two samples on a line: exact along the line, zero slope across it
    model.add([1.0, 0.0, 0.0], [3.0])
    fit = model.query(np.array([0.5, 0.0, 0.0]))
    assert fit.status == "ridge" and fit.indices.size == 2
    np.testing.assert_allclose(fit.y, [2.0], atol=1e-5)
    np.testing.assert_allclose(fit.beta[0, :3], [2.0, 0.0, 0.0], atol=1e-5)
    # K larger than the memory but enough samples for a full fit: all samples, plain lstsq
    for x in RNG.normal(size=(6, 3)):
        model.add(x, [x @ [1.0, 2.0, 3.0] - 1.0])
    fit = model.query(np.zeros(3))
    assert fit.indices.size == 8 and fit.status == "lstsq"
    assert np.isfinite(fit.beta).all()


def test_duplicate_inputs_give_mean_and_zero_slope():
    model = LocalLinearModel(2, 1, capacity=100, k=12)
    for y in [1.0, 2.0, 3.0, 6.0] * 5:
        model.add([0.5, -0.5], [y])
    fit = model.query(np.array([0.0, 0.0]))
    assert fit.status == "ridge" and fit.indices.size == 12
    assert np.isfinite(fit.beta).all()
    np.testing.assert_allclose(fit.y, [model.memory.Y[fit.indices, 0].mean()], atol=1e-9)
    np.testing.assert_allclose(fit.beta[0, :2], 0.0, atol=1e-6)
    # duplicates mixed with spread in one direction only: rank deficient, still finite
    model = LocalLinearModel(2, 1, capacity=100, k=10)
    for t in np.linspace(-1, 1, 10):
        model.add([t, 0.3], [2 * t + 1])
    fit = model.query(np.array([0.2, 0.3]))
    assert fit.status == "ridge"
    np.testing.assert_allclose(fit.y, [1.4], atol=1e-6)
    np.testing.assert_allclose(fit.beta[0, :2], [2.0, 0.0], atol=1e-5)


def test_oldest_rule_overwrites_in_insertion_order():
    mem = SampleMemory(3, 1, 1, replacement="oldest")
    slots = [mem.add([float(i)], [float(i)]) for i in range(7)]
    assert slots == [0, 1, 2, 0, 1, 2, 0]
    np.testing.assert_array_equal(mem.X[:, 0], [6.0, 4.0, 5.0])
    assert mem.full and mem.size == 3


def test_redundancy_rule_keeps_informative_samples():
    # memory full of samples on a plane plus one off-plane sample; new plane samples must
    # replace redundant plane samples, never the informative off-plane one
    model = LocalLinearModel(2, 1, capacity=40, k=8, replacement="redundancy")
    for x in RNG.uniform(-1, 1, size=(39, 2)):
        model.add(x, [x.sum()])
    bump = model.add(np.array([0.0, 0.0]), [5.0])
    for x in RNG.uniform(-1, 1, size=(200, 2)):
        model.add(x, [x.sum()])
    assert model.memory.full
    assert model.memory.X[bump].tolist() == [0.0, 0.0] and model.memory.Y[bump, 0] == 5.0
    # the score is the squared misfit under the pre-insertion model
    slot = model.memory.slot_for_new()
    fit = model.query(np.array([0.5, 0.5]), residuals=True)
    s = model.add(np.array([0.5, 0.5]), [7.0], fit=fit)
    assert s == slot
    assert model.memory.score[s] == pytest.approx((7.0 - fit.y[0]) ** 2)


def test_periodic_input_uses_wrapped_distance():
    model = LocalLinearModel(1, 1, capacity=100, k=4, periods=[2 * np.pi])
    for t in np.linspace(-np.pi, np.pi, 60, endpoint=False):
        model.add([t], [np.cos(t)])
    fit = model.query(np.array([np.pi - 0.01]))
    angles = model.memory.X[fit.indices, 0]
    assert (np.abs(angles) > 2.9).all() and (angles < 0).any()  # neighbours across ±π
    assert fit.y[0] == pytest.approx(-1.0, abs=0.01)


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda m: m.query(np.zeros(2)), r"x: expected shape \(3,\), got shape \(2,\)"),
        (lambda m: m.query(np.array([0.0, np.nan, 0.0])), "x: contains non-finite"),
        (lambda m: m.add(np.zeros(3), np.zeros(3)), r"y: expected shape \(2,\)"),
        (lambda m: m.add(np.zeros(3), [np.inf, 0.0]), "y: contains non-finite"),
        (lambda m: m.predict(np.zeros((4, 2))), r"x: expected shape \(3,\) or \(B, 3\)"),
    ],
)
def test_llr_rejects_bad_input(call, message):
    model = LocalLinearModel(3, 2, capacity=10, k=3)
    with pytest.raises(ValueError, match=message):
        call(model)


def test_llr_rejects_bad_parameters():
    with pytest.raises(ValueError, match="input_blocks"):
        LocalLinearModel(3, 1, 10, 3, input_blocks=(2, 2))
    with pytest.raises(ValueError, match="scaling: expected positive"):
        LocalLinearModel(2, 1, 10, 3, scaling=[1.0, 0.0])
    with pytest.raises(ValueError, match="replacement"):
        SampleMemory(10, 2, 1, replacement="random")
    with pytest.raises(ValueError, match="k: expected an integer >= 1"):
        LocalLinearModel(2, 1, 10, 0)
    with pytest.raises(ValueError, match="periods"):
        LocalLinearModel(2, 1, 10, 3, periods=[-1.0, None])


# -- the write primitive (shared by the LLR critic and the LLR actor of MLAC) ----------------
def filled_model(n: int = 60, k: int = 7, m: int = 2) -> LocalLinearModel:
    model = LocalLinearModel(2, m, capacity=100, k=k, scaling=[1.0, 0.1], replacement="oldest")
    rng = np.random.default_rng(3)
    for x in rng.uniform(-2, 2, size=(n, 2)) * [1.0, 10.0]:
        model.add(x, np.sin(x[:1]) + x[1:] * 0.05 if m == 1 else np.r_[np.sin(x[0]), x[1] * 0.1])
    return model


def test_move_toward_moves_exactly_the_k_nearest_by_the_step():
    model = filled_model()
    q = np.array([0.3, 4.0])
    fit = model.query(q)
    before = model.memory.Y.copy()
    target, step = np.array([2.0, -1.0]), 0.25
    delta = model.move_toward(fit, target, step)
    # the independent expectation: Δ = step (target − ŷ(q)) on the brute-force K nearest
    near = brute_force_neighbours(model.memory.X[: model.memory.size], q, np.array([1, 0.1]), 7)
    expected = before.copy()
    expected[sorted(near)] += step * (target - fit.y)
    np.testing.assert_array_equal(model.memory.Y, expected)  # every other sample untouched
    np.testing.assert_allclose(delta, step * (target - fit.y))
    # a common shift of all neighbours moves the local prediction by exactly that fraction
    np.testing.assert_allclose(model.query(q).y, fit.y + step * (target - fit.y), atol=1e-12)


def test_move_toward_with_weights_and_bounds():
    model = filled_model(m=1)
    q = np.array([-0.5, 0.0])
    fit = model.query(q)
    before = model.memory.Y[:, 0].copy()
    w = np.zeros(model.memory.size)
    w[[3, 10, 11]] = [1.0, 0.5, 0.25]  # eligibility traces: only these slots may change
    model.move_toward(fit, 7.0, 0.1, weights=w)
    change = model.memory.Y[: model.memory.size, 0] - before[: model.memory.size]
    np.testing.assert_allclose(change, w * 0.1 * (7.0 - fit.y[0]), rtol=1e-12, atol=0)
    # bounds clip the written rows only
    mem = model.memory
    idx = np.array([0, 1])
    other = mem.Y[2:].copy()
    mem.move_outputs(100.0, idx, bounds=(-1.0, 1.0))
    np.testing.assert_array_equal(mem.Y[idx, 0], [1.0, 1.0])
    np.testing.assert_array_equal(mem.Y[2:], other)
    with pytest.raises(ValueError, match="indices"):
        mem.move_outputs(1.0, np.array([mem.size]))
