"""Elementwise operations and comparisons on the small arrays of the per-step paths."""

from __future__ import annotations

import numpy as np

__all__ = ["clip", "same_state"]

_maximum, _minimum = np.maximum, np.minimum


def clip(x: np.ndarray, low, high, out: np.ndarray | None = None) -> np.ndarray:
    """``np.clip(x, low, high)`` as ``minimum(maximum(x, low), high)``: the same values
    (NaN propagates; only the sign of a zero at a bound of zero may differ) without
    ``np.clip``'s Python dispatch, which costs several µs on an array of one or two entries."""
    if out is None:
        return _minimum(_maximum(x, low), high)
    _maximum(x, low, out=out)
    return _minimum(out, high, out=out)


def same_state(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two states hold the same numbers (NaN equals nothing; an empty cache holds NaN).

    ``a.tolist() == b.tolist()``: for a few entries a tenth of the time of
    ``(a == b).all()``. Each ``tolist`` makes new float objects, so the list comparison's
    identity shortcut never makes a NaN equal to itself."""
    return a.shape == b.shape and a.tolist() == b.tolist()
