"""Triangular (piecewise-linear "hat") basis functions on an equidistant grid (thesis ``tbf``).

Per dimension j the hat of centre c_{j,k} is ``h_{j,k}(s_j) = max(0, 1 - |s_j - c_{j,k}| / Δ_j)``
and feature i is the product ``Π_j h_{j,i_j}(s_j)`` (multilinear interpolation weights). On
the grid the hats of every dimension sum to one, so the features are a partition of unity
and need no normalisation. States outside ``[low, high]`` in a non-periodic dimension are
clipped to the boundary (the edge features then keep value 1 and zero slope), so the
partition of unity holds everywhere.

The Jacobian is piecewise constant: ``∂h_{j,k}/∂s_j = -sign(s_j - c_{j,k}) / Δ_j`` inside the
support, 0 outside it and where the state is clipped. At a kink (a state exactly on a
centre) the symmetric value 0 is used for that centre's hat, which keeps Σ_i ∂φ_i/∂s = 0.
"""

from __future__ import annotations

import numpy as np

from lrsel.features.base import SeparableGrid

__all__ = ["TriangularGrid"]


class TriangularGrid(SeparableGrid):
    """Hat-function grid with the same centre layout as :class:`lrsel.features.RbfGrid`.

    Parameters
    ----------
    low, high, count, periodic:
        The centre grid, see :class:`lrsel.features.base.TensorGrid`. The hats of a periodic
        dimension wrap around (their support is measured with the wrapped distance).
    """

    def _factors(
        self, S: np.ndarray, dims: np.ndarray | None, derivative: bool
    ) -> tuple[np.ndarray, np.ndarray | None]:
        g = self.grid
        sel = slice(None) if dims is None else dims
        lo, hi = g.clip_low[sel], g.clip_high[sel]
        dx = g.spacing[sel][:, None]
        Sc = np.clip(S, lo, hi)
        D = g.displacement(Sc, dims)
        D /= dx  # displacement in spacings
        F = 1.0 - np.abs(D)
        np.maximum(F, 0.0, out=F)
        F *= g.valid[sel]
        if not derivative:
            return F, None
        inside = ((S > lo) & (S < hi))[:, :, None]  # strictly inside: not clipped
        G = -np.sign(D) / dx
        G *= (F > 0.0) & inside
        return F, G
