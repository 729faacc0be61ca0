"""Actor step sizes: small components an actor-critic takes by name (thesis chapter 3).

Every rule turns an ascent direction ``g`` (the vanilla gradient F w of VAC, the natural
gradient w of NAC, or SAC's δ ε φ) into the actor step Δϑ, ``ϑ ← ϑ + Δϑ``:

``fixed``       Δϑ = α g                                    (eqs 2-43, 4-9)
``normalised``  Δϑ = α g / ‖g‖                              (eq 4-17, NAC)
``lm``          Δϑ = (κ DDᵀ − H)⁻¹ g, Levenberg–Marquardt in ascent form (below)
``eig``         Δϑ = g / |λ_absmax(H)|                       (section 5-1-3; LeCun et al. 1993)

The thesis prints LM as a descent method (eqs 3-4, 3-5):
``x ← x − (H + κDDᵀ)⁻¹ J`` with κ ≥ 0 and D nonsingular. Maximising ρ(ϑ) with gradient g and
Hessian H is the same method applied to −ρ (J = −g, H ← −H), which gives the ascent step

    Ĥ = H − κ DDᵀ,   Δϑ = −Ĥ⁻¹ g = (κ DDᵀ − H)⁻¹ g.

κ → 0 gives the Newton ascent step −H⁻¹g; κ → ∞ with D = I gives g/κ, a gradient step of
size 1/κ (claim C3.1). The step is an ascent step whenever Ĥ is negative definite, i.e.
κ > λ_max(D⁻¹HD⁻ᵀ).

Damping (how κ or the trust region adapts) uses the ratio of the actual to the predicted
improvement (eq 3-10, ascent form; the quadratic model is eq 3-2):

    ϱ = (ρ(ϑ + Δϑ) − ρ(ϑ)) / (gᵀΔϑ + ½ ΔϑᵀHΔϑ)

* the Dias et al. (2006) rule (eq 3-11): κ/2 if ϱ ≥ 0.75, 2κ if ϱ ≤ 0.25, else κ;
* Moré's trust region (eqs 3-7, 3-9): the step must satisfy ‖DΔϑ‖ ≤ Z, and
  Z ← 2‖DΔϑ‖ if ϱ > 0.75, Z ← Z/4 if ϱ < 0.25 (the thesis leaves the value in [Z/10, Z/2]
  open; Moré interpolates, we take Z/4, ``shrink`` = 1/4, as THESIS-AC §2.1 proposes),
  else unchanged. Within the bound κ is the smallest damping ≥ 0 that keeps Ĥ negative
  definite and the step inside the region (Moré's Lagrange multiplier), found by bisection
  on the eigen-decomposition of D⁻¹HD⁻¹.

D is I (van den Boom & de Schutter 2009; Dias et al.) or Moré's diagonal (eq 3-6):
d_i ← max(d_i, |g_i|), started at |g_i| of the first gradient (a zero entry is replaced by
the smallest positive one, or 1, so D stays nonsingular: our choice, the thesis is silent).

The initial κ: "It should be chosen at least large enough to render Ĥ₀ positive definite"
(chapter 3; negative definite in the ascent form). Unless given, κ₀ = max(λ_max, 0) +
|λ_absmax| of the first Hessian (THESIS-AC §2.2), which is > λ_max whenever H ≠ 0.

``ρ`` is not observable in RL: the agent estimates the improvement (e.g. the mean return of
the trials after the step minus before, or the critic's V(s₀)) and calls
``LevenbergMarquardtStep.feedback(actual)``; without feedback κ (or Z) stays where it is.
With ``retract=True`` (the line-search variant, chapter 3: "an unsuccessful step is
retracted and κ is increased") ``feedback`` returns False when ϱ < 0 and the agent restores
ϑ.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

__all__ = [
    "STEP_RULES",
    "ActorStep",
    "absmax_eigenvalue",
    "EigenvalueStep",
    "FixedStep",
    "LevenbergMarquardtStep",
    "NormalisedStep",
    "dias_damping",
    "improvement_ratio",
    "initial_damping",
    "lm_descent_step",
    "lm_step",
    "more_scaling",
    "more_trust_region",
]


# -- pure functions ---------------------------------------------------------------------
def lm_descent_step(J: np.ndarray, H: np.ndarray, kappa: float, D: np.ndarray | None = None):
    """The printed LM step (eqs 3-4, 3-5): Δx = −(H + κ DDᵀ)⁻¹ J, D diagonal (a vector of
    its entries) or None for I."""
    d2 = np.ones(len(J)) if D is None else np.asarray(D, float) ** 2
    return -np.linalg.solve(H + kappa * np.diag(d2), J)


def lm_step(g: np.ndarray, H: np.ndarray, kappa: float, D: np.ndarray | None = None):
    """The ascent LM step Δϑ = (κ DDᵀ − H)⁻¹ g (module docstring), D as in
    ``lm_descent_step``."""
    return lm_descent_step(-np.asarray(g, float), -np.asarray(H, float), kappa, D)


def improvement_ratio(actual: float, g: np.ndarray, H: np.ndarray, step: np.ndarray) -> float:
    """ϱ = actual / (gᵀΔϑ + ½ΔϑᵀHΔϑ) (eq 3-10, ascent form); −inf if the predicted
    improvement is not positive (the model promised nothing: treat as a failure)."""
    predicted = float(g @ step + 0.5 * step @ H @ step)
    return float(actual) / predicted if predicted > 0 else -np.inf


def dias_damping(kappa: float, ratio: float) -> float:
    """Eq 3-11: κ/2 if ϱ ≥ 0.75; 2κ if ϱ ≤ 0.25; κ otherwise."""
    if ratio >= 0.75:
        return 0.5 * kappa
    if ratio <= 0.25:
        return 2.0 * kappa
    return kappa


def more_trust_region(radius: float, ratio: float, scaled_step: float, shrink: float = 0.25):
    """Eq 3-9: Z ← 2‖DΔx‖ if ϱ > 0.75; Z ← ``shrink``·Z (in [1/10, 1/2]) if ϱ < 0.25;
    else Z."""
    if not 0.1 <= shrink <= 0.5:
        raise ValueError(f"shrink: expected a value in [0.1, 0.5], got {shrink}")
    if ratio > 0.75:
        return 2.0 * float(scaled_step)
    if ratio < 0.25:
        return shrink * radius
    return radius


def more_scaling(d: np.ndarray | None, g: np.ndarray) -> np.ndarray:
    """Eq 3-6: d_i ← max(d_i, |∂_i f|), d₀ = |∂f(x₀)| (zero entries made positive, see the
    module docstring)."""
    a = np.abs(np.asarray(g, float))
    d = a if d is None else np.maximum(d, a)
    if not (d > 0).all():
        pos = d[d > 0]
        d = np.where(d > 0, d, pos.min() if pos.size else 1.0)
    return d


def initial_damping(H: np.ndarray) -> float:
    """κ₀ = max(λ_max(H), 0) + |λ_absmax(H)| (THESIS-AC §2.2): Ĥ₀ = H − κ₀I is negative
    definite whenever H ≠ 0."""
    lam = np.linalg.eigvalsh(0.5 * (H + H.T))
    return float(max(lam[-1], 0.0) + np.abs(lam).max())


def absmax_eigenvalue(H: np.ndarray) -> float:
    """The eigenvalue of the symmetric part of H with the largest magnitude (signed)."""
    lam = np.linalg.eigvalsh(0.5 * (H + H.T))
    return float(lam[np.argmax(np.abs(lam))])


# -- step components -------------------------------------------------------------------
class ActorStep(Protocol):
    """What an actor asks of a step rule."""

    needs_hessian: bool

    def step(self, g: np.ndarray, H: np.ndarray | None = None) -> np.ndarray:
        """Δϑ for ascent direction ``g`` (and a Hessian estimate if ``needs_hessian``)."""
        ...

    def feedback(self, actual: float) -> bool:
        """The measured improvement of the last step; False asks to retract it."""
        ...


class _NoFeedback:
    def feedback(self, actual: float) -> bool:
        return True


@dataclass
class FixedStep(_NoFeedback):
    """Δϑ = α g (α: the actor learning rate α_a)."""

    alpha: float
    needs_hessian = False

    def step(self, g: np.ndarray, H: np.ndarray | None = None) -> np.ndarray:
        return self.alpha * np.asarray(g, float)


@dataclass
class NormalisedStep(_NoFeedback):
    """Δϑ = α g/‖g‖ (eq 4-17); a zero g gives a zero step."""

    alpha: float
    needs_hessian = False

    def step(self, g: np.ndarray, H: np.ndarray | None = None) -> np.ndarray:
        g = np.asarray(g, float)
        norm = float(np.linalg.norm(g))
        return g * (self.alpha / norm) if norm > 0 else np.zeros_like(g)


@dataclass
class EigenvalueStep(_NoFeedback):
    """Δϑ = g/|λ_absmax(H)| (section 5-1-3: "the inverse of the largest eigenvalue might be
    used as an actor step size"); no learning rate. A zero H gives a zero step."""

    needs_hessian = True
    last_alpha: float = 0.0

    def step(self, g: np.ndarray, H: np.ndarray | None = None) -> np.ndarray:
        if H is None:
            raise ValueError("the eig step needs a Hessian estimate")
        lam = abs(absmax_eigenvalue(H))
        self.last_alpha = 1.0 / lam if lam > 0 else 0.0
        return self.last_alpha * np.asarray(g, float)


Damping = Literal["dias", "trust-region"]
Scaling = Literal["identity", "more"]


class LevenbergMarquardtStep:
    """Ascent LM step with the Dias damping rule or Moré's trust region (module docstring).

    Parameters
    ----------
    damping:
        ``"dias"`` (eq 3-11, κ adapted) or ``"trust-region"`` (eq 3-9, Z adapted).
    scaling:
        D: ``"identity"`` or ``"more"`` (eq 3-6).
    kappa0:
        Initial κ (``None``: ``initial_damping`` of the first Hessian).
    radius0:
        Initial trust-region bound Z₀ in ‖DΔϑ‖ units ("a bound in which the Taylor series
        expansion is presumed to be valid").
    retract:
        The line-search variant: ``feedback`` returns False when ϱ < 0.
    """

    needs_hessian = True

    def __init__(
        self,
        damping: Damping = "dias",
        scaling: Scaling = "identity",
        kappa0: float | None = None,
        radius0: float = 1.0,
        retract: bool = False,
        shrink: float = 0.25,
    ) -> None:
        if damping not in ("dias", "trust-region"):
            raise ValueError(f"damping: expected dias or trust-region, got {damping!r}")
        if scaling not in ("identity", "more"):
            raise ValueError(f"scaling: expected identity or more, got {scaling!r}")
        if kappa0 is not None and not kappa0 >= 0:
            raise ValueError(f"kappa0: expected a value >= 0, got {kappa0}")
        if not radius0 > 0:
            raise ValueError(f"radius0: expected a value > 0, got {radius0}")
        self.damping, self.scaling = damping, scaling
        self.kappa = kappa0
        self.radius = float(radius0)
        self.retract = bool(retract)
        self.shrink = float(shrink)
        self.d: np.ndarray | None = None
        self._last: tuple[np.ndarray, np.ndarray, np.ndarray, float] | None = None

    def _scale(self, g: np.ndarray) -> np.ndarray:
        if self.scaling == "more":
            self.d = more_scaling(self.d, g)
        else:
            self.d = np.ones(len(g))
        return self.d

    def step(self, g: np.ndarray, H: np.ndarray | None = None) -> np.ndarray:
        if H is None:
            raise ValueError("the lm step needs a Hessian estimate")
        g = np.asarray(g, float)
        H = 0.5 * (np.asarray(H, float) + np.asarray(H, float).T)
        d = self._scale(g)
        # in y = DΔϑ: (κI − D⁻¹HD⁻¹) y = D⁻¹g
        Hs = H / np.outer(d, d)
        lam, V = np.linalg.eigh(Hs)
        c = V.T @ (g / d)
        if self.kappa is None:
            self.kappa = initial_damping(Hs)
        if self.damping == "trust-region":
            self.kappa = self._trust_kappa(lam, c)
        if not self.kappa > lam[-1]:
            # Ĥ would not be negative definite: raise κ as for κ₀ ("at least large enough")
            self.kappa = initial_damping(Hs)
        y = V @ (c / (self.kappa - lam)) if self.kappa > lam[-1] else np.zeros_like(c)
        step = y / d
        self._last = (g, H, step, float(np.linalg.norm(y)))
        return step

    def _trust_kappa(self, lam: np.ndarray, c: np.ndarray) -> float:
        """The smallest κ ≥ max(λ_max, 0) with ‖y(κ)‖ ≤ Z, ‖y(κ)‖² = Σ c_i²/(κ − λ_i)²."""
        low = max(float(lam[-1]), 0.0)

        def norm(k: float) -> float:
            return float(np.sqrt(np.sum((c / (k - lam)) ** 2)))

        if lam[-1] < 0 and norm(0.0) <= self.radius:
            return 0.0  # the Newton step is an ascent step inside the region
        cn = float(np.linalg.norm(c))
        if cn == 0.0:
            return low
        high = low + cn / self.radius + 1e-300  # ‖y‖ ≤ ‖c‖/(κ − λ_max) ≤ Z there
        lo = np.nextafter(low, np.inf)
        for _ in range(200):
            mid = 0.5 * (lo + high)
            if norm(mid) > self.radius:
                lo = mid
            else:
                high = mid
            if high - lo <= 1e-12 * high:
                break
        return high

    def feedback(self, actual: float) -> bool:
        """Adapt κ (Dias) or Z (Moré) from the measured improvement of the last step."""
        if self._last is None:
            return True
        g, H, step, scaled = self._last
        ratio = improvement_ratio(actual, g, H, step)
        self.ratio = ratio
        if self.damping == "dias":
            self.kappa = dias_damping(self.kappa, ratio)
        else:
            self.radius = more_trust_region(self.radius, ratio, scaled, self.shrink)
        return not (self.retract and ratio < 0)


STEP_RULES = ("fixed", "normalised", "lm", "eig")
