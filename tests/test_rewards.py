"""lrsel.rewards.wrap_angles_at against wrap_angle."""

import numpy as np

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
