"""Policies the actors and value learners share: a linear Gaussian policy and ε-greedy.

``GaussianPolicy`` (eq 2-41, Appendix A-1): a ~ 𝒩(μ(s), diag(σ²)) with μ_j(s) = ϑ_jᵀφ(s),
one weight row ϑ_j per action component and σ fixed. The actor samples *unclipped*
actions (the environment clips them to the action box): the thesis treats the saturation as
part of the environment, so the policy's action space is (−∞, ∞) and ψ, the Fisher matrix
and the Hessians below use the drawn action (Appendix A-1-2). With independent components
(our extension to several action dimensions, as chapter 8 asks for the arm):

    ln π(s, a) = Σ_j −(a_j − μ_j)²/(2σ_j²) − ln(σ_j √(2π))
    ψ = ∂ln π/∂ϑ = [((a_j − μ_j)/σ_j²) φ(s)]_j                    (A-5, A-6)
    ∂²ln π/∂ϑ² = −blockdiag_j(φ(s)φ(s)ᵀ/σ_j²)                        (A-50, sign read)
    E_a[ψψᵀ] = blockdiag_j(φ(s)φ(s)ᵀ/σ_j²), the Fisher matrix's integrand  (4-3 … 4-5)

The parameters are one flat vector ``params`` (a view of the weight rows, in the order of
ψ), so an actor step is ``policy.params += Δϑ``.

``EpsilonGreedy`` (section 2-1-2): with probability ε an action drawn uniformly from all
actions (it may coincide with the greedy one), otherwise the greedy one, ties broken at
random.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from lrsel import kernels, kernels_ac
from lrsel.checks import as_per_dim, as_states, as_unit, as_vector
from lrsel.features.base import Features, SeparableGrid, grid_states

__all__ = ["EpsilonGreedy", "GaussianPolicy"]


class GaussianPolicy:
    """Gaussian policy with a mean linear in the features (see the module docstring).

    Parameters
    ----------
    features:
        φ over the state (n features).
    action_dim:
        m, the number of action components.
    sigma:
        Exploration standard deviation σ per action component (scalar broadcasts), action
        units, ``> 0``.
    theta0:
        Initial parameters, a scalar or ``(m * n,)`` (default 0: μ ≡ 0, section 4-2-2).
    """

    def __init__(
        self,
        features: Features,
        action_dim: int,
        sigma: Sequence[float] | float,
        theta0: np.ndarray | float = 0.0,
    ) -> None:
        if not isinstance(features, Features):
            raise ValueError(f"features: expected a Features instance, got {type(features)}")
        self.features = features
        self.dim = features.dim
        self.n_features = features.n_features
        self.action_dim = int(action_dim)
        self.sigma = as_per_dim(sigma, self.action_dim, "sigma")
        if not (self.sigma > 0).all():
            raise ValueError(f"sigma: expected values > 0, got {self.sigma}")
        self.inv_var = 1.0 / self.sigma**2
        n = self.action_dim * self.n_features
        self.weights = as_per_dim(theta0, n, "theta0").reshape(self.action_dim, self.n_features)

    @property
    def n_params(self) -> int:
        return self.weights.size

    @property
    def params(self) -> np.ndarray:
        """ϑ as one vector ``(m * n,)``, a view: writing it changes the policy."""
        return self.weights.reshape(-1)

    @params.setter
    def params(self, value: np.ndarray) -> None:
        self.weights.reshape(-1)[:] = as_vector(value, self.n_params, "params")

    # -- evaluation --------------------------------------------------------------------
    def phi(self, s: np.ndarray) -> np.ndarray:
        """φ(s) ``(n,)`` of one state (pass it to the ``*_from`` methods to reuse it)."""
        return self.features._phi(as_vector(s, self.dim, "s").reshape(1, -1))[0]

    def mean(self, s: np.ndarray) -> np.ndarray:
        """μ(s): ``(d,)`` → ``(m,)``, ``(B, d)`` → ``(B, m)`` (unclipped)."""
        S, batched = as_states(s, self.dim, "s")
        mu = self.features._phi(S) @ self.weights.T
        return mu if batched else mu[0]

    def mean_from(self, phi: np.ndarray) -> np.ndarray:
        return self.weights @ phi

    def mean_on_grid(self, axes: Sequence[np.ndarray | float]) -> np.ndarray:
        """μ on the tensor grid spanned by ``axes``, shape ``(P_0, …, m)`` (a fast product
        per axis on separable features)."""
        if isinstance(self.features, SeparableGrid):
            maps = [self.features.grid_evaluate(w, axes) for w in self.weights]
            return np.stack(maps, axis=-1)
        S, shape = grid_states(axes, self.dim)
        return self.mean(S).reshape(*shape, self.action_dim)

    def sample(self, s: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """a ~ 𝒩(μ(s), diag(σ²)), unclipped ``(m,)``."""
        return self.sample_from(self.phi(s), rng)

    def sample_from(self, phi: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return self.sample_around(self.mean_from(phi), rng)

    def sample_around(self, mu: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """a ~ 𝒩(μ, diag(σ²)) given the mean μ(s) ``(m,)`` (as :meth:`sample_from`)."""
        return mu + self.sigma * rng.standard_normal(self.action_dim)

    def log_prob(self, s: np.ndarray, a: np.ndarray) -> float:
        """ln π(s, a) of the unclipped action ``a`` ``(m,)``."""
        z = (as_vector(a, self.action_dim, "a") - self.mean(s)) / self.sigma
        return float(
            -0.5 * z @ z - np.log(self.sigma).sum() - 0.5 * self.action_dim * math.log(2 * math.pi)
        )

    def add_to_params(self, delta: np.ndarray) -> None:
        """ϑ ← ϑ + Δϑ in place, ``(m * n,)``: ``params += delta`` without the setter's copy
        of ϑ onto itself, with the setter's check (non-finite parameters raise)."""
        flat = self.weights.reshape(-1)
        flat += delta
        as_vector(flat, self.n_params, "params")

    def add_outer(self, c: np.ndarray, phi: np.ndarray) -> None:
        """ϑ_j ← ϑ_j + c_j φ ``(m,)``, ``(n,)`` in place: the weights plus ``np.outer(c, φ)``,
        the same numbers without the temporary (not validated: a per-step call)."""
        if kernels.ENABLED:
            kernels_ac.add_outer(self.weights, c, phi)
        else:
            self.weights += np.outer(c, phi)

    # -- derivatives with respect to ϑ -------------------------------------------------
    def score(self, s: np.ndarray, a: np.ndarray) -> np.ndarray:
        """ψ = ∂ln π(s, a)/∂ϑ ``(m * n,)``, the compatible features (A-6)."""
        phi = self.phi(s)
        return self.score_from(phi, as_vector(a, self.action_dim, "a"), self.mean_from(phi))

    def score_from(self, phi: np.ndarray, a: np.ndarray, mu: np.ndarray) -> np.ndarray:
        """ψ from φ(s), the drawn action and μ(s) (no feature evaluation)."""
        if a.shape == mu.shape == (1,):
            # one component: np.outer(c, φ) is φ·c, with c = (a − μ)/σ² by the same two
            # IEEE operations on Python floats
            return phi * ((a.item(0) - mu.item(0)) * self.inv_var.item(0))
        c = (a - mu) * self.inv_var
        return (c[:, None] * phi).reshape(-1)  # np.outer's own broadcast, without its checks

    def log_hessian(self, s: np.ndarray) -> np.ndarray:
        """∂²ln π/∂ϑ² ``(m n, m n)`` = −blockdiag(φφᵀ/σ_j²); it does not depend on a."""
        return -self.fisher_term(self.phi(s))

    def fisher_term(self, phi: np.ndarray) -> np.ndarray:
        """E_a[ψψᵀ] at one state: blockdiag_j(φφᵀ/σ_j²) ``(m n, m n)`` (eqs 4-3 to 4-5)."""
        n, m = self.n_features, self.action_dim
        outer = np.outer(phi, phi)
        F = np.zeros((m * n, m * n))
        for j in range(m):
            F[j * n : (j + 1) * n, j * n : (j + 1) * n] = outer * self.inv_var[j]
        return F


class EpsilonGreedy:
    """ε-greedy choice among ``n_actions`` discrete actions (section 2-1-2, eq 6-40).

    ``epsilon`` may be changed between choices (e.g. per trial by a schedule)."""

    def __init__(self, n_actions: int, epsilon: float) -> None:
        if int(n_actions) < 1:
            raise ValueError(f"n_actions: expected an integer >= 1, got {n_actions}")
        self.n_actions = int(n_actions)
        self.epsilon = as_unit(epsilon, "epsilon")

    @staticmethod
    def greedy(q: np.ndarray) -> int:
        """The first action with the largest value (deterministic, for greedy mode)."""
        return int(np.argmax(q))

    def choose(self, q: np.ndarray, rng: np.random.Generator) -> int:
        """An action index: random with probability ε, else greedy with random tie-break."""
        if rng.random() < self.epsilon:
            return int(rng.integers(self.n_actions))
        v = q.tolist()  # a unique, finite-sum maximum in Python: a tenth of NumPy's calls
        m = max(v)
        if v.count(m) == 1 and not math.isnan(sum(v)):
            return v.index(m)
        best = np.flatnonzero(q == np.max(q))
        return int(best[0] if best.size == 1 else rng.choice(best))

    def probabilities(self, q: np.ndarray) -> np.ndarray:
        """π(a | s) of every action under ``choose``: ε/n each, plus (1 − ε) shared by the
        maximisers."""
        best = q == np.max(q)
        return self.epsilon / self.n_actions + (1.0 - self.epsilon) * best / best.sum()
