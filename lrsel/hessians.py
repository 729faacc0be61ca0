"""Policy-Hessian estimators of thesis chapter 5, one small component each.

Every estimator works on a fixed policy (or, for BFGS, along the actor's own steps) and
returns an n×n matrix for ϑ ∈ Rⁿ; the thesis judges them by the eigenvalues (claims C5.1 to
C5.9). The inputs are what an actor-critic has at hand: the score ψ = ∇π/π = ∂ln π/∂ϑ, the
log-density Hessian ∂²ln π/∂ϑ² (``GaussianPolicy.score_from`` / ``log_hessian``), rewards,
critic values, and gradient estimates.

``Hmdp``          Algorithm 5.1 (Kakade 2001b): likelihood-ratio traces of ∇π/π and
                  ∇²π/π = ∂²ln π + ψψᵀ, with the cross terms y; g = g_k/k, H = H_k/k.
``GaussNewton``   eq 5-3, H̃ = JᵀJ with J the (row) gradient: the outer product of the mean
                  gradient estimate, rank 1 and positive semidefinite (why the thesis
                  rejects it for ascent).
``H2``            Furmston & Barber's H₂ as the thesis extends it (eqs 5-13 … 5-18):
                  H₂ ≈ (1/N) Σ_i Ṽ(s_i) ∂²ln π(s_i) = −(1/(Nσ²)) Σ_i Ṽ(s_i) φφᵀ, Ṽ = max(V, 0).
``Bfgs``          eq 5-19 with q = J(x_{k+1}) − J(x_k) (5-20), H₀ = h₀ I.
``Asp``           Spall's (2000) adaptive simultaneous perturbation, eqs 5-21, 5-22.

Batches: ``Hmdp`` and ``H2`` take an optional leading batch dimension on every input
(B independent streams, e.g. B trials simulated side by side); their results then have it
too.

Deviations and open points, stated where they are made:

* HMDP: the thesis discounts the new term too, z ← γ(z + ψ); Kakade and GPOMDP use
  z ← γz + ψ. ``discount_new_term`` picks the printed form (default) or Kakade's.
* H₂: (5-15) has 1/σ², the experiment's (5-18) drops it (σ = 1 there). We keep it, by
  accumulating Ṽ ∂²ln π (which carries 1/σ²); the sign is the corrected one (a negative
  semidefinite H₂ for Ṽ ≥ 0, THESIS-AC §4.4). ``clip_negative=False`` uses V itself
  (the finite-horizon H₂ of eq 5-12 with a return as the weight).
* BFGS: an update whose curvature |qᵀΔx| or |ΔxᵀH̃Δx| is below ``tiny`` is skipped
  (THESIS-AC §4.5). The update is the same for +ρ and −ρ, so H₀ = −I (``h0=-1``) is the
  "negative definite" variant with the same formula.
* ASP: ``feedback=True`` adds Spall's (2009) feedback term, which removes the error that
  the off-diagonal products Γ_iΓ_j of one perturbation add to each per-iteration estimate
  (our extension; the thesis used plain averaging, the default).
"""

from __future__ import annotations

import numpy as np

__all__ = ["HESSIANS", "Asp", "Bfgs", "GaussNewton", "H2", "Hmdp", "eigen_summary"]

HESSIANS = ("hmdp", "gauss-newton", "h2", "bfgs", "asp")


def _sym(H: np.ndarray) -> np.ndarray:
    return 0.5 * (H + np.swapaxes(H, -1, -2))


class Hmdp:
    """Algorithm 5.1, "Hessian for a Markov Decision Process" (Kakade 2001b).

    Per step, after drawing a from π and observing r_{k+1}::

        y ← γ(y + ψ zᵀ + z ψᵀ)       (line 5, z still the previous trace)
        z ← γ(z + ψ)                 (line 6; Kakade, ``discount_new_term=False``: γz + ψ,
                                      and likewise γy + ψzᵀ + zψᵀ and γz̃ + ∇²π/π)
        z̃ ← γ(z̃ + ∇²π/π)             (line 7), ∇²π/π = ∂²ln π + ψψᵀ
        g ← g + r z;  H ← H + r z̃ + r y   (lines 8, 9)

    and g = g/k, H = H/k (lines 11, 12). With γ = 1 and the traces started at each trial's
    start, E[g] and E[H] over trials of K steps are ∇ and ∇² of E[Σ_k r_{k+1}]/K exactly
    (the likelihood-ratio identity ∇²p/p = ∂²ln p + ∂ln p ∂ln pᵀ).
    """

    def __init__(self, n: int, gamma: float, discount_new_term: bool = True, batch=()) -> None:
        self.n, self.gamma = int(n), float(gamma)
        self.discount_new_term = bool(discount_new_term)
        self.batch = tuple(np.atleast_1d(batch).astype(int)) if np.size(batch) else ()
        self.reset()

    def reset(self) -> None:
        """Zero every trace and sum (line 1)."""
        n, b = self.n, self.batch
        self.z = np.zeros((*b, n))
        self.zt = np.zeros((*b, n, n))
        self.y = np.zeros((*b, n, n))
        self.g_sum = np.zeros((*b, n))
        self.H_sum = np.zeros((*b, n, n))
        self.k = 0

    def begin_trial(self) -> None:
        """Restart the traces z, z̃, y (episodic use, THESIS-AC §0.3); sums are kept."""
        self.z[...] = 0.0
        self.zt[...] = 0.0
        self.y[...] = 0.0

    def observe(self, psi: np.ndarray, log_hessian: np.ndarray, r: np.ndarray | float) -> None:
        """One step: ψ ``(…, n)``, ∂²ln π ``(…, n, n)`` at (s_k, a_k), reward r_{k+1}."""
        gam = self.gamma
        psi = np.asarray(psi, float)
        r = np.asarray(r, float)[..., None]
        outer = psi[..., :, None] * self.z[..., None, :]
        if self.discount_new_term:
            self.y += outer + np.swapaxes(outer, -1, -2)
            self.y *= gam
        else:
            self.y *= gam
            self.y += outer + np.swapaxes(outer, -1, -2)
        ratio2 = log_hessian + psi[..., :, None] * psi[..., None, :]
        if self.discount_new_term:
            self.z += psi
            self.z *= gam
            self.zt += ratio2
            self.zt *= gam
        else:
            self.z *= gam
            self.z += psi
            self.zt *= gam
            self.zt += ratio2
        self.g_sum += r * self.z
        self.H_sum += r[..., None] * (self.zt + self.y)
        self.k += 1

    def gradient(self) -> np.ndarray:
        return self.g_sum / max(self.k, 1)

    def hessian(self) -> np.ndarray:
        return self.H_sum / max(self.k, 1)


class GaussNewton:
    """Eq 5-3, H̃ = JᵀJ: the outer product of the running mean of the gradient estimates
    passed to ``observe`` (rank 1, positive semidefinite)."""

    def __init__(self, n: int) -> None:
        self.n = int(n)
        self.reset()

    def reset(self) -> None:
        self.mean = np.zeros(self.n)
        self.count = 0

    def observe(self, gradient: np.ndarray) -> None:
        self.count += 1
        self.mean += (np.asarray(gradient, float) - self.mean) / self.count

    def hessian(self) -> np.ndarray:
        return np.outer(self.mean, self.mean)


class H2:
    """Furmston & Barber's approximate Hessian H₂ (eqs 5-15, 5-17, 5-18).

    ``observe(log_hessian, value)`` after each action selection adds Ṽ(s_k) ∂²ln π(s_k) with
    Ṽ = max(V, 0) (``clip_negative``); ``hessian()`` is the mean over the k samples. With the
    Gaussian policy ∂²ln π = −φφᵀ/σ², this is H₂ = −(1/(kσ²)) Σ Ṽ φφᵀ, negative semidefinite
    and, as the thesis notes, rank-deficient until every feature has been active.
    ``forget(η)`` discounts the sum (our η_H for use along a learning run, as F's η_F)."""

    def __init__(self, n: int, clip_negative: bool = True, batch=()) -> None:
        self.n = int(n)
        self.clip_negative = bool(clip_negative)
        self.batch = tuple(np.atleast_1d(batch).astype(int)) if np.size(batch) else ()
        self.reset()

    def reset(self) -> None:
        self.sum = np.zeros((*self.batch, self.n, self.n))
        self.count = 0.0

    def observe(self, log_hessian: np.ndarray, value: np.ndarray | float) -> None:
        v = np.asarray(value, float)
        if self.clip_negative:
            v = np.maximum(v, 0.0)
        self.sum += v[..., None, None] * log_hessian
        self.count += 1.0

    def forget(self, eta: float) -> None:
        self.sum *= eta
        self.count *= eta

    def hessian(self) -> np.ndarray:
        return self.sum / max(self.count, 1e-300)


class Bfgs:
    """BFGS Hessian update along the iterates (eqs 5-19, 5-20), H₀ = h₀ I.

    ``observe(x, J)`` at each iterate (the actor parameters and the gradient estimate there);
    from the second call on, Δx = x − x_prev and q = J − J_prev update H̃. ``changes`` holds
    ‖H̃_{k+1} − H̃_k‖_F/‖H̃_k‖_F per update (C5.7); ``skipped`` counts skipped updates."""

    def __init__(self, n: int, h0: float = 1.0, tiny: float = 1e-12) -> None:
        self.n, self.h0, self.tiny = int(n), float(h0), float(tiny)
        self.reset()

    def reset(self) -> None:
        self.H = self.h0 * np.eye(self.n)
        self._x: np.ndarray | None = None
        self._J: np.ndarray | None = None
        self.updates = 0
        self.skipped = 0
        self.changes: list[float] = []

    def update(self, dx: np.ndarray, q: np.ndarray) -> bool:
        """One update (5-19) with step Δx and gradient change q; False if skipped."""
        H = self.H
        Hdx = H @ dx
        qdx, dHd = float(q @ dx), float(dx @ Hdx)
        if abs(qdx) < self.tiny or abs(dHd) < self.tiny:
            self.skipped += 1
            return False
        new = H + np.outer(q, q) / qdx - np.outer(Hdx, Hdx) / dHd
        new = _sym(new)
        norm = np.linalg.norm(H)
        self.changes.append(float(np.linalg.norm(new - H) / norm) if norm > 0 else np.inf)
        self.H = new
        self.updates += 1
        return True

    def observe(self, x: np.ndarray, J: np.ndarray) -> None:
        x, J = np.array(x, float), np.array(J, float)
        if self._x is not None:
            self.update(x - self._x, J - self._J)
        self._x, self._J = x, J

    def hessian(self) -> np.ndarray:
        return self.H


class Asp:
    """Adaptive simultaneous perturbation (Spall 2000; eqs 5-21, 5-22).

    Per iteration i: ``perturbation(rng)`` draws Γ_i ∈ {−1, 1}ⁿ; the caller evaluates the
    gradient at x + χΓ_i and x − χΓ_i and passes δG_i = G(x + χΓ) − G(x − χΓ) to
    ``update``. The per-iteration estimate is Ĥ_i = ½(M + Mᵀ) with the thesis' "vector
    divide" M_jl = δG_l/(2χΓ_j), and H̃_k = (1/k)Σ Ĥ_i."""

    def __init__(self, n: int, chi: float, feedback: bool = False) -> None:
        if not chi > 0:
            raise ValueError(f"chi: expected a value > 0, got {chi}")
        self.n, self.chi, self.feedback = int(n), float(chi), bool(feedback)
        self.reset()

    def reset(self) -> None:
        self.H = np.zeros((self.n, self.n))
        self.k = 0

    def perturbation(self, rng: np.random.Generator) -> np.ndarray:
        return rng.choice(np.array([-1.0, 1.0]), self.n)

    def update(self, delta_g: np.ndarray, gamma: np.ndarray) -> np.ndarray:
        """Add one iteration's δG for perturbation Γ; returns H̃_k."""
        M = np.asarray(delta_g, float)[None, :] / (2.0 * self.chi * np.asarray(gamma)[:, None])
        Hi = _sym(M)
        if self.feedback and self.k > 0:
            D = np.outer(gamma, gamma) - np.eye(self.n)  # Γ Γ⁻ᵀ − I for ±1 entries
            Hi = Hi - _sym(self.H @ D)
        self.k += 1
        self.H += (Hi - self.H) / self.k
        return self.H

    def hessian(self) -> np.ndarray:
        return self.H


def eigen_summary(Hs: np.ndarray) -> dict[str, np.ndarray]:
    """Per estimate ``(…, n, n)``: λ_max (algebraic), λ_absmax (signed, largest magnitude),
    λ_min, |λ|_min, negative definiteness and the condition number |λ|max/|λ|min (M9)."""
    lam = np.linalg.eigvalsh(_sym(np.asarray(Hs, float)))
    mag = np.abs(lam)
    idx = np.argmax(mag, axis=-1)
    absmax = np.take_along_axis(lam, idx[..., None], -1)[..., 0]
    with np.errstate(divide="ignore"):
        cond = mag.max(-1) / mag.min(-1)
    return {
        "lam_max": lam[..., -1],
        "lam_absmax": absmax,
        "lam_min": lam[..., 0],
        "abs_min": mag.min(-1),
        "negative_definite": lam[..., -1] < 0,
        "cond": cond,
    }
