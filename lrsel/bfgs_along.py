"""BFGS built along a regular VAC or NAC run, as in thesis Table 5-2 (section 5-2-1).

The thesis runs VAC (and NAC) with its tuned parameters and builds the BFGS estimate (eq
5-19) from successive actor updates: Δϑ_k = ϑ_{k+1} − ϑ_k is the actor's own step and
q_{k+1} = J(ϑ_{k+1}) − J(ϑ_k) (5-20) the change of the gradient the steps are made on (F w
for VAC, w for NAC), H₀ = I. One trial from ϑ₀ ∈ {0, ϑ*} gives one estimate; over 100 of
them it reports the mean and standard deviation of "the largest eigenvalue".

Here the inputs come from the agent's gradient log (``record_gradients=true``): every row
with ``updated = 1`` holds the w and F w of one actor update, and the parameters before
each update follow from ϑ₀ and :func:`lrsel.actors.actor_step` (the function the agent
steps with), so no agent code is involved.

A property of the estimator used in the report (``tests/test_bfgs_along.py``): each update
(5-19) changes H̃ only in span{q, H̃Δx}, so after K updates from H₀ = h₀I at least n − 2K
eigenvalues still equal h₀. With the pendulum's n = 100 and the 13–50 updates of one
trial, H₀ = I therefore keeps λ_max ≥ 1 > 0: the estimate cannot be negative definite, and
a negative "largest eigenvalue" in Table 5-2 must be the one of largest magnitude.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from lrsel.actors import actor_step
from lrsel.hessians import Bfgs

__all__ = ["bfgs_along", "table_5_2", "update_path"]


def update_path(
    log: dict[str, np.ndarray], theta0: np.ndarray, kind: str, alpha: float, trial: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The actor updates of ``trial`` in a gradient log (``GradientLog.arrays()``).

    Returns ``(thetas, J, steps)``, each ``(K, n)``: ϑ_k before update k (ϑ₀ = ``theta0``
    at the trial's start), the gradient J_k the update was made on (F w for
    ``kind="vanilla"``, else w) and the step Δϑ_k = actor_step(kind, α, w_k, F w_k).
    Valid for the fixed actor step only (``actor_step=fixed``)."""
    sel = (log["trial"] == trial) & (log["updated"] == 1)
    w, Fw = log["w"][sel], log["Fw"][sel]
    J = Fw if kind == "vanilla" else w
    theta = np.array(theta0, dtype=float).reshape(-1)
    thetas, steps = np.empty_like(J), np.empty_like(J)
    for k in range(len(J)):  # K ≤ ~50 actor updates; each step depends on the one before
        thetas[k] = theta
        steps[k] = actor_step(kind, alpha, w[k], Fw[k])
        theta = theta + steps[k]
    return thetas, J, steps


def bfgs_along(thetas: np.ndarray, J: np.ndarray, h0: float = 1.0) -> Bfgs:
    """BFGS (5-19, 5-20) fed the iterates ϑ_k and gradients J_k in order, H₀ = h₀ I."""
    thetas, J = np.asarray(thetas, float), np.asarray(J, float)
    est = Bfgs(thetas.shape[1], h0=h0)
    for x, g in zip(thetas, J, strict=True):
        est.observe(x, g)
    return est


def table_5_2(eigenvalues: Sequence[np.ndarray]) -> dict:
    """The Table 5-2 statistics over one estimate per repetition, given each estimate's
    eigenvalues (ascending or not): mean and sample std of λ_max (algebraic) and of
    λ_absmax (signed, largest magnitude); the share of estimates with λ_absmax > 0 (the
    sign change the thesis notes); the share negative definite; n."""
    lam = np.sort(np.asarray([np.asarray(e, float) for e in eigenvalues]), axis=1)
    lam_max = lam[:, -1]
    absmax = lam[np.arange(len(lam)), np.argmax(np.abs(lam), axis=1)]
    ddof = 1 if len(lam) > 1 else 0
    return {
        "lam_max": [float(lam_max.mean()), float(lam_max.std(ddof=ddof))],
        "lam_absmax": [float(absmax.mean()), float(absmax.std(ddof=ddof))],
        "absmax_positive": float(np.mean(absmax > 0)),
        "negative_definite": float(np.mean(lam_max < 0)),
        "n": int(len(lam)),
    }
