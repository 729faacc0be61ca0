"""Small argument validators shared by the numerical building blocks.

They run on hot paths (every feature evaluation, every critic update), so each one costs a
few microseconds at most: no copy when the input already is a finite float64 array of the
right shape. Every failure raises :class:`ValueError` with a one-line message that names the
argument, the expected shape and what was received.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = [
    "as_vector",
    "as_batch",
    "as_states",
    "as_scalar",
    "as_int",
    "as_unit",
    "as_positive",
    "as_per_dim",
    "as_flags",
]

_F64 = np.dtype(np.float64)


def _to_f64(x: object, name: str) -> np.ndarray:
    if type(x) is np.ndarray and x.dtype == _F64:  # noqa: E721 - exact type is the fast path
        return x
    try:
        return np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(
            f"{name}: expected a float array, got {type(x).__name__} ({err})"
        ) from None


_vdot = np.vdot
_SMALL = 16  # up to this many entries a Python sum is the faster test (0.25 vs 0.75 µs)


def _finite(arr: np.ndarray, name: str) -> np.ndarray:
    # A finite sum (of the entries for a few of them, in Python; else of their squares, by
    # np.vdot) implies finite entries (nan/inf propagate); only an overflowing sum of finite
    # entries needs the exact, slower element-wise test. Neither raises floating-point
    # warnings, so extreme but finite values pass silently.
    quick = sum(arr.ravel().tolist()) if arr.size <= _SMALL else _vdot(arr, arr)
    if not math.isfinite(quick) and not np.isfinite(arr).all():
        raise ValueError(f"{name}: contains non-finite values (nan or inf): {arr!r}"[:300])
    return arr


def as_vector(x: object, dim: int, name: str) -> np.ndarray:
    """Return ``x`` as a finite float64 array of shape ``(dim,)`` (no copy if already one)."""
    # fast path, the per-step case: a small finite float64 vector, tested inline as _finite
    if (
        type(x) is np.ndarray  # noqa: E721 - exact type, as _to_f64
        and x.dtype == _F64
        and x.shape == (dim,)
        and dim <= _SMALL
        and math.isfinite(sum(x.tolist()))
    ):
        return x
    arr = _to_f64(x, name)
    if arr.shape != (dim,):
        raise ValueError(f"{name}: expected shape ({dim},), got shape {arr.shape}")
    return _finite(arr, name)


def as_batch(x: object, dim: int, name: str) -> np.ndarray:
    """Return ``x`` as a finite float64 array of shape ``(B, dim)``, ``B >= 1``."""
    arr = _to_f64(x, name)
    if arr.ndim != 2 or arr.shape[1] != dim or arr.shape[0] < 1:
        raise ValueError(f"{name}: expected shape (B, {dim}) with B >= 1, got shape {arr.shape}")
    return _finite(arr, name)


def as_states(x: object, dim: int, name: str) -> tuple[np.ndarray, bool]:
    """Accept one state ``(dim,)`` or a batch ``(B, dim)``.

    Returns ``(array, batched)``; ``array`` is always 2-D ``(B, dim)`` (a single state becomes
    ``(1, dim)``, a view) so callers can run one vectorised code path.
    """
    arr = _to_f64(x, name)
    if arr.shape == (dim,):
        return _finite(arr, name).reshape(1, dim), False
    if arr.ndim == 2 and arr.shape[1] == dim and arr.shape[0] >= 1:
        return _finite(arr, name), True
    raise ValueError(f"{name}: expected shape ({dim},) or (B, {dim}), got shape {arr.shape}")


def as_scalar(x: object, name: str) -> float:
    """Return ``x`` as a finite Python float (accepts 0-d and size-1 arrays)."""
    try:
        v = float(x)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        shape = getattr(x, "shape", None)
        raise ValueError(
            f"{name}: expected a finite scalar, got {type(x).__name__}"
            + (f" of shape {shape}" if shape is not None else "")
        ) from None
    if not math.isfinite(v):
        raise ValueError(f"{name}: expected a finite scalar, got {v}")
    return v


def as_int(x: object, name: str, minimum: int = 0) -> int:
    """Return ``x`` as an ``int >= minimum`` (bool and non-integral floats are rejected)."""
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)):
        raise ValueError(f"{name}: expected an integer >= {minimum}, got {x!r}")
    if x < minimum:
        raise ValueError(f"{name}: expected an integer >= {minimum}, got {x}")
    return int(x)


def as_unit(x: object, name: str) -> float:
    """Return ``x`` as a float in the closed interval [0, 1] (discounts, trace decays)."""
    v = as_scalar(x, name)
    if not 0.0 <= v <= 1.0:
        raise ValueError(f"{name}: expected a value in [0, 1], got {v}")
    return v


def as_positive(x: object, name: str, allow_zero: bool = False) -> float:
    """Return ``x`` as a finite float ``> 0`` (or ``>= 0`` with ``allow_zero``)."""
    v = as_scalar(x, name)
    if v < 0.0 or (v == 0.0 and not allow_zero):
        raise ValueError(f"{name}: expected a value {'>=' if allow_zero else '>'} 0, got {v}")
    return v


def as_per_dim(x: object, dim: int, name: str) -> np.ndarray:
    """Broadcast a scalar or a length-``dim`` sequence to a finite float64 ``(dim,)`` array."""
    arr = _to_f64(x, name)
    if arr.ndim == 0:
        arr = np.full(dim, float(arr))
    elif arr.shape != (dim,):
        raise ValueError(f"{name}: expected a scalar or shape ({dim},), got shape {arr.shape}")
    return _finite(arr, name).copy()


def as_flags(x: Sequence[bool] | bool | None, dim: int, name: str) -> np.ndarray:
    """Broadcast ``None``/bool/sequence of bools to a boolean ``(dim,)`` array."""
    if x is None:
        return np.zeros(dim, dtype=bool)
    arr = np.asarray(x)
    if arr.ndim == 0:
        arr = np.full(dim, bool(arr))
    if arr.shape != (dim,) or arr.dtype != bool:
        raise ValueError(f"{name}: expected a bool or {dim} bools, got {x!r}")
    return arr.copy()
