"""lrsel.rewards: wrap_angles_at and QuadraticReward.wrap (with and without its kernel)
against wrap_angle."""

import numpy as np
import pytest

from lrsel.rewards import wrap_angle, wrap_angles_at


def test_wrap_angles_at_equals_wrap_angle_bit_for_bit():
    rng = np.random.default_rng(1)
    edges = [np.pi, -np.pi, 0.0, -0.0, 2 * np.pi, -2 * np.pi, 3 * np.pi, 1e300, -1e-300]
    X = np.concatenate([rng.normal(0.0, 20.0, (4000, 3)), np.reshape(edges * 3, (-1, 3))])
    for row in X:
        got = wrap_angles_at(row.copy(), [0, 2])
        want = row.copy()
        want[[0, 2]] = wrap_angle(row[[0, 2]])
        assert np.array_equal(got, want) and np.array_equal(np.signbit(got), np.signbit(want))


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")  # ±inf
@pytest.mark.parametrize("enabled", [True, False], ids=["kernels", "numpy"])
@pytest.mark.parametrize("kernel_loops", ["compiled", "python"], indirect=True)
def test_quadratic_reward_wrap_equals_wrap_angle_on_the_periodic_columns_bit_for_bit(
    monkeypatch, kernel_loops, enabled
):
    import pickle

    from lrsel import kernels
    from lrsel.rewards import QuadraticReward

    kernel_loops(kernels)
    monkeypatch.setattr(kernels, "ENABLED", enabled)
    rng = np.random.default_rng(2)
    edges = [np.pi, -np.pi, 0.0, -0.0, 2 * np.pi, -2 * np.pi, 3 * np.pi, 1e300, -1e-300]
    edges += [np.nan, np.inf, -np.inf]
    X = np.concatenate([rng.normal(0.0, 20.0, (500, 3)), np.reshape(edges * 3, (-1, 3))])
    periodic = np.array([True, False, True])
    reward = QuadraticReward(np.ones(3), np.ones(1), periodic)
    state = pickle.loads(pickle.dumps(reward)).__dict__
    del state["_periodic_index"]  # as pickled before the index existed, loaded as pickle does
    old = QuadraticReward.__new__(QuadraticReward)
    old.__setstate__(state)
    X0, want = X.copy(), X.copy()
    want[:, periodic] = wrap_angle(X[:, periodic])
    for r in (reward, old):
        pairs = [(r.wrap(X), want)] + [(r.wrap(x), w) for x, w in zip(X, want, strict=True)]
        for got, expected in pairs:
            assert np.array_equal(got, expected, equal_nan=True)
            assert np.array_equal(np.signbit(got), np.signbit(expected))
        # a batch of batches, and a column-major input (whose copy must be wrapped in place)
        got = r.wrap(np.stack([X, X[::-1]]))
        assert np.array_equal(got, np.stack([want, want[::-1]]), equal_nan=True)
        assert np.array_equal(r.wrap(np.asfortranarray(X)), want, equal_nan=True)
    assert np.array_equal(X, X0, equal_nan=True)  # the input is not written
    still = QuadraticReward(np.ones(3), np.ones(1), np.zeros(3, dtype=bool))
    assert still.wrap(X) is X
