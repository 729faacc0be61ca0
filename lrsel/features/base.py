"""Feature (basis-function) maps φ: S → Rⁿ and the shared machinery of tensor-product grids.

Conventions used by every basis in :mod:`lrsel.features`:

* ``dim`` is the state dimension d, ``n_features`` the number of features n.
* ``f(s)`` with one state ``s`` of shape ``(d,)`` returns φ(s) of shape ``(n,)``; with a batch
  of shape ``(B, d)`` it returns ``(B, n)``.
* ``f.jacobian(s)`` returns ∂φ/∂s of shape ``(n, d)`` (entry ``[i, j] = ∂φ_i/∂s_j``) for one
  state and ``(B, n, d)`` for a batch. ``f.phi_and_jacobian(s)`` returns both at once.
* States are in the units of the task (rad, rad/s, ...); bounds ``low``/``high`` use the same
  units.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np

from lrsel.checks import as_flags, as_int, as_per_dim, as_states

__all__ = ["Features", "TensorGrid", "SeparableGrid", "box", "grid_states", "product_jacobian"]


class Features(ABC):
    """A feature map with its state Jacobian.

    Subclasses implement the batched kernels :meth:`_phi` and :meth:`_phi_jac` on a validated
    ``(B, d)`` float64 array; this class handles validation and the single-state shapes.
    """

    dim: int
    n_features: int

    @abstractmethod
    def _phi(self, S: np.ndarray) -> np.ndarray:
        """φ for validated states ``S`` of shape ``(B, d)`` → ``(B, n)``."""

    @abstractmethod
    def _phi_jac(self, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(φ, ∂φ/∂s) for validated ``S`` of shape ``(B, d)`` → ``(B, n)``, ``(B, n, d)``."""

    def __call__(self, s: np.ndarray) -> np.ndarray:
        """φ(s): ``(d,)`` → ``(n,)`` or ``(B, d)`` → ``(B, n)``."""
        S, batched = as_states(s, self.dim, "s")
        out = self._phi(S)
        return out if batched else out[0]

    def jacobian(self, s: np.ndarray) -> np.ndarray:
        """∂φ/∂s: ``(d,)`` → ``(n, d)`` or ``(B, d)`` → ``(B, n, d)``."""
        return self.phi_and_jacobian(s)[1]

    def phi_and_jacobian(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Both φ(s) and ∂φ/∂s, sharing the work (shapes as in ``__call__``/``jacobian``)."""
        S, batched = as_states(s, self.dim, "s")
        phi, jac = self._phi_jac(S)
        return (phi, jac) if batched else (phi[0], jac[0])

    def __repr__(self) -> str:
        return f"{type(self).__name__}(dim={self.dim}, n_features={self.n_features})"


def product_jacobian(F: np.ndarray, G: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Value and Jacobian of product features φ_i = Π_j F[..., i, j].

    ``F`` holds the per-dimension factors of every feature and ``G`` their derivatives with
    respect to s_j, both of shape ``(..., n, d)``. Returns φ ``(..., n)`` and
    ``∂φ_i/∂s_j = G[..., i, j] Π_{k≠j} F[..., i, k]`` ``(..., n, d)``, with the exclusive
    product built from prefix and suffix cumulative products (no division, so factors that
    are exactly zero are handled).
    """
    d = F.shape[-1]
    if d == 1:
        return F[..., 0], G.copy()
    excl = np.ones_like(F)
    np.cumprod(F[..., :-1], axis=-1, out=excl[..., 1:])
    suffix = np.cumprod(F[..., :0:-1], axis=-1)[..., ::-1]
    excl[..., :-1] *= suffix
    return excl[..., 0] * F[..., 0], G * excl


def box(
    low: Sequence[float] | float, high: Sequence[float] | float, dim: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Validated per-dimension bounds ``low < high`` as float64 ``(d,)`` arrays.

    ``d`` is ``dim`` if given, else the length of whichever bound is a sequence (1 if both
    are scalars); scalars broadcast.
    """
    d = max(np.size(low), np.size(high)) if dim is None else as_int(dim, "dim", minimum=1)
    lo = as_per_dim(low, d, "low")
    hi = as_per_dim(high, d, "high")
    if not (hi > lo).all():
        raise ValueError(f"high: expected high > low in every dimension, got {lo} and {hi}")
    return lo, hi


class TensorGrid:
    """Centres on an equidistant tensor-product grid, one axis per state dimension.

    Parameters
    ----------
    low, high:
        Per-dimension bounds of the centres, state units.
    count:
        Number of centres per dimension, each ``>= 2``. Scalars among ``low``, ``high``
        and ``count`` broadcast to the length of the others.
    periodic:
        Per-dimension flags (default: none periodic, as in the thesis). A periodic dimension
        has period ``high - low`` and ``count`` centres ``low + k (high - low) / count``,
        ``k = 0 … count-1`` (``high`` coincides with ``low`` and is not repeated); distances
        along it are wrapped to ``[-period/2, period/2)``. A non-periodic dimension has
        ``count`` centres from ``low`` to ``high`` inclusive.

    Feature ``i`` has multi-index ``index[i]`` (C order: dimension 0 varies slowest), i.e.
    ``i = np.ravel_multi_index(index[i], count)``.
    """

    def __init__(
        self,
        low: Sequence[float] | float,
        high: Sequence[float] | float,
        count: Sequence[int] | int,
        periodic: Sequence[bool] | bool | None = None,
    ) -> None:
        # the dimension is the length of whichever of low/high/count is a sequence
        d = max(np.size(low), np.size(high), np.size(count))
        cnt = np.asarray(count)
        if cnt.ndim == 0:
            cnt = np.full(d, cnt)
        if cnt.shape != (d,) or not np.issubdtype(cnt.dtype, np.integer) or (cnt < 2).any():
            raise ValueError(f"count: expected integers >= 2 per dimension, got {count!r}")
        lo, hi = box(low, high, d)
        self.dim = d
        self.count = cnt.astype(np.intp)
        self._cnt = tuple(int(c) for c in cnt)
        self.low, self.high = lo, hi
        self.periodic = as_flags(periodic, d, "periodic")
        self.period = np.where(self.periodic, hi - lo, np.inf)
        self.spacing = np.where(self.periodic, (hi - lo) / cnt, (hi - lo) / (cnt - 1))
        # bounds a state is clipped to by bases that saturate (none along periodic axes)
        self.clip_low = np.where(self.periodic, -np.inf, lo)
        self.clip_high = np.where(self.periodic, np.inf, hi)
        self.axes = [lo[j] + self.spacing[j] * np.arange(cnt[j]) for j in range(d)]
        cmax = int(cnt.max())
        self._cpad = np.zeros((d, cmax))
        self._pad = np.zeros((d, cmax))  # 0 on real centres, +inf on padding slots
        for j, ax in enumerate(self.axes):
            self._cpad[j, : ax.size] = ax
            self._pad[j, ax.size :] = np.inf
        self.valid = np.isfinite(self._pad)
        self.ragged = bool((cnt != cmax).any())  # padding slots exist
        self.n_features = int(np.prod(cnt))
        self.index = np.indices(tuple(cnt)).reshape(d, -1).T.copy()  # (n, d)
        self._dims = np.arange(d)
        self._flat = (self._dims * cmax + self.index).ravel()  # gather index into (d, cmax)
        self._any_periodic = bool(self.periodic.any())

    @property
    def centres(self) -> np.ndarray:
        """Centre coordinates, shape ``(n, d)`` in feature order."""
        return self._cpad[self._dims, self.index]

    def displacement(self, S: np.ndarray, dims: np.ndarray | None = None) -> np.ndarray:
        """``s_j - c_{j,k}`` for states ``(B, k)`` along ``dims`` → ``(B, k, cmax)``.

        Periodic dimensions are wrapped to ``[-period/2, period/2)``; padding slots hold
        finite garbage (mask them with :attr:`valid` or ``_pad``).
        """
        D = S[:, :, None] - (self._cpad if dims is None else self._cpad[dims])
        if self._any_periodic:
            per = self.periodic if dims is None else self.periodic[dims]
            if per.any():
                P = (self.period if dims is None else self.period[dims])[per][None, :, None]
                D[:, per] = (D[:, per] + 0.5 * P) % P - 0.5 * P
        return D

    def gather(self, A: np.ndarray) -> np.ndarray:
        """Pick each feature's per-dimension entry: ``(B, d, cmax)`` → ``(B, n, d)``."""
        B = A.shape[0]
        return A.reshape(B, -1).take(self._flat, axis=1).reshape(B, self.n_features, self.dim)

    def outer(self, F: np.ndarray) -> np.ndarray:
        """Tensor (outer) product of per-dimension factors ``(B, d, cmax)`` → ``(B, n)``."""
        B = F.shape[0]
        cnt = self._cnt
        if B == 1:
            out = F[0, 0, : cnt[0]]
            for j in range(1, self.dim):
                out = np.multiply.outer(out, F[0, j, : cnt[j]]).ravel()
            return out.reshape(1, -1)
        out = F[:, 0, : cnt[0]]
        for j in range(1, self.dim):
            out = (out[:, :, None] * F[:, j, None, : cnt[j]]).reshape(B, -1)
        return out


class SeparableGrid(Features):
    """Features that are products of 1-D factors on a :class:`TensorGrid`.

    Subclasses implement :meth:`_factors`, returning per-dimension factors and their
    derivatives on the padded ``(B, k, cmax)`` layout (padding slots must be 0).
    """

    def __init__(
        self,
        low: Sequence[float] | float,
        high: Sequence[float] | float,
        count: Sequence[int] | int,
        periodic: Sequence[bool] | bool | None = None,
    ) -> None:
        self.grid = TensorGrid(low, high, count, periodic)

    @abstractmethod
    def _factors(
        self, S: np.ndarray, dims: np.ndarray | None, derivative: bool
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Per-dimension factors ``F`` and (if ``derivative``) ``∂F/∂s_j`` for ``S (B, k)``.

        ``dims`` lists the k grid dimensions the columns of ``S`` belong to (``None``: all).
        """

    @property
    def dim(self) -> int:  # type: ignore[override]
        return self.grid.dim

    @property
    def n_features(self) -> int:  # type: ignore[override]
        return self.grid.n_features

    @property
    def centres(self) -> np.ndarray:
        """Centre coordinates ``(n, d)`` in feature order (see :class:`TensorGrid`)."""
        return self.grid.centres

    def _phi(self, S: np.ndarray) -> np.ndarray:
        return self.grid.outer(self._factors(S, None, False)[0])

    def _phi_jac(self, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        F, G = self._factors(S, None, True)
        return product_jacobian(self.grid.gather(F), self.grid.gather(G))

    def grid_evaluate(
        self,
        weights: np.ndarray,
        axes: Sequence[np.ndarray | float],
        derivative: int | None = None,
    ) -> np.ndarray:
        """θᵀφ(s) (or ∂(θᵀφ)/∂s_j) on the tensor grid of states spanned by ``axes``.

        Fast path for value and policy heat maps: with ``axes[j]`` the ``P_j`` coordinates
        along dimension j (a scalar fixes that dimension), the result has shape
        ``(P_0, …, P_{d-1})`` and costs d small matrix products instead of
        ``ΠP_j × n`` feature evaluations. E.g. for a 2-D grid it is ``F₀ Θ F₁ᵀ``.

        ``weights`` has shape ``(n,)``; ``derivative=j`` differentiates along dimension j.
        """
        from lrsel.checks import as_vector

        theta = as_vector(weights, self.n_features, "weights")
        if len(axes) != self.dim:
            raise ValueError(f"axes: expected {self.dim} coordinate arrays, got {len(axes)}")
        if derivative is not None and derivative not in range(self.dim):
            raise ValueError(f"derivative: expected None or 0..{self.dim - 1}, got {derivative}")
        T = theta.reshape(tuple(self.grid.count))
        for j, ax in enumerate(axes):
            x = np.atleast_1d(np.asarray(ax, dtype=np.float64))
            if x.ndim != 1 or not np.isfinite(x).all():
                raise ValueError(f"axes[{j}]: expected finite 1-D coordinates, got shape {x.shape}")
            F, G = self._factors(x[:, None], np.array([j]), derivative == j)
            M = (G if derivative == j else F)[:, 0, : self.grid.count[j]]  # (P_j, c_j)
            # contract axis j of T with M; moving the new axis back keeps the order
            T = np.moveaxis(np.tensordot(M, T, axes=([1], [j])), 0, j)
        return T


def grid_states(axes: Sequence[np.ndarray | float], dim: int) -> tuple[np.ndarray, tuple]:
    """All states of the tensor grid spanned by ``axes`` (an array or a scalar per state
    component) as ``(P, dim)`` rows in C order, and the grid's shape ``(P_0, …)``."""
    if len(axes) != dim:
        raise ValueError(f"axes: expected {dim} coordinate arrays, got {len(axes)}")
    cols = [np.atleast_1d(np.asarray(a, dtype=np.float64)) for a in axes]
    shape = tuple(len(c) for c in cols)
    mesh = np.meshgrid(*cols, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=1), shape
