"""lrsel.arrays.clip against np.clip."""

import numpy as np

from lrsel.arrays import clip


def test_clip_equals_np_clip_with_and_without_out():
    rng = np.random.default_rng(2)
    low, high = np.array([-3.0, -0.1]), np.array([3.0, 0.2])
    X = np.vstack([rng.normal(0.0, 4.0, (2000, 2)), [[np.nan, np.inf], [-np.inf, 0.2]]])
    for x in X:
        want = np.clip(x, low, high)
        np.testing.assert_array_equal(clip(x, low, high), want)
        out = np.empty(2)
        assert clip(x, low, high, out=out) is out
        np.testing.assert_array_equal(out, want)
    # in place (out is the input) and scalar bounds
    x = X[:50].copy()
    clip(x, -1.0, 1.0, out=x)
    np.testing.assert_array_equal(x, np.clip(X[:50], -1.0, 1.0))
