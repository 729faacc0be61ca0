"""Per-call cost of the numerical building blocks, each beside its naive computation.

    python scripts/bench_blocks.py            # about a minute or two on one core

Rows (µs per call unless marked; best of a few repeats, ``time.perf_counter``):

* φ(s) and φ + ∂φ/∂s of the normalised RBF grid, 400 centres (20×20, pendulum) and 2401
  (7×7×7×7, the arm grid of section 7-2-2), one state: separable ``RbfGrid`` against one
  exponential per centre (eqs 6-24/6-25, 6-32 written per centre). Plus a 64×48 value heat
  map: ``grid_evaluate`` against evaluating the batch of 3072 states per centre.
* LSTD, n = 225 (5×3×5×3), 400, 2401: one per-step update (recursive Sherman–Morrison on
  A⁻¹ with in-place BLAS) against ``A += outer(e, u)`` plus a fresh ``np.linalg.solve``
  each step; and the batched mode (record each step, one GEMM + LU solve at the end of a
  100-step trial, amortised per step) against the same naive step.
* LLR query with 6 inputs and 4 outputs (the arm's process model), N = 2000 and 5000 stored
  samples, K = 30 and 80: vectorised search + ``dgelsy`` fit against a Python loop over the
  memory for the distances, a sort, and ``np.linalg.lstsq``.

OpenBLAS runs single-threaded (``OPENBLAS_NUM_THREADS=1`` unless already set), which was the
faster setting on the two contended cores this was written on (docs: STACK.md section 5).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import time  # noqa: E402
from collections.abc import Callable  # noqa: E402

import numpy as np  # noqa: E402

from lrsel.critics import LstdCritic  # noqa: E402
from lrsel.features import RbfGrid  # noqa: E402
from lrsel.llr import LocalLinearModel  # noqa: E402

RNG = np.random.default_rng(0)


def per_call(fn: Callable[[], object], number: int, repeat: int = 3) -> float:
    """Best-of-``repeat`` seconds per call of ``fn`` over ``number`` calls."""
    fn()
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def row(label: str, fast: float, naive: float, unit: str = "us") -> None:
    scale = {"us": 1e6, "ms": 1e3}[unit]
    print(
        f"  {label:<44} {fast * scale:>11.1f} {naive * scale:>12.1f} {unit}   x{naive / fast:>8.1f}"
    )


def header(title: str) -> None:
    print(f"\n{title}")
    print(f"  {'':<44} {'lrsel':>11} {'naive':>12}      {'speed-up':>9}")


# -- RBF features ---------------------------------------------------------------------------
def naive_phi(C: np.ndarray, half_inv_var: np.ndarray, s: np.ndarray) -> np.ndarray:
    bar = np.exp(-(((C - s) ** 2) @ half_inv_var))
    return bar / bar.sum()


def naive_phi_jac(C: np.ndarray, var: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    D = (s - C) / var  # B⁻¹(s - c_i)
    bar = np.exp(-0.5 * ((s - C) ** 2 / var).sum(axis=1))
    tot = bar.sum()
    phi = bar / tot
    jac = -phi[:, None] * (D - (bar[:, None] * D).sum(axis=0) / tot)  # eq 6-32
    return phi, jac


def bench_rbf_case(name: str, f: RbfGrid) -> None:
    s = RNG.uniform(-0.5, 0.5, size=f.dim)
    C, var = f.centres, f.variance
    h = 0.5 / var
    assert np.allclose(f(s), naive_phi(C, h, s))
    assert np.allclose(f.jacobian(s), naive_phi_jac(C, var, s)[1])
    n = 4000 if f.n_features < 1000 else 1500
    row(f"phi, {name}", per_call(lambda: f(s), n), per_call(lambda: naive_phi(C, h, s), n))
    row(
        f"phi + dphi/ds, {name}",
        per_call(lambda: f.phi_and_jacobian(s), n // 2),
        per_call(lambda: naive_phi_jac(C, var, s), n // 2),
    )


def bench_heat_map(f: RbfGrid) -> None:
    theta = RNG.normal(size=f.n_features)
    axes = [np.linspace(-np.pi, np.pi, 64), np.linspace(-25.0, 25.0, 48)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 2)
    C, h = f.centres, 0.5 / f.variance

    def naive_map() -> np.ndarray:
        bar = np.exp(-np.einsum("bnd,d->bn", (pts[:, None, :] - C) ** 2, h))
        return (bar / bar.sum(axis=1, keepdims=True)) @ theta

    assert np.allclose(f.grid_evaluate(theta, axes).ravel(), naive_map())
    row(
        "V heat map 64x48, 400 centres",
        per_call(lambda: f.grid_evaluate(theta, axes), 200),
        per_call(naive_map, 3),
        unit="ms",
    )


def bench_rbf() -> None:
    header("Normalised RBF grid, one state")
    pendulum = RbfGrid([-np.pi, -25.0], [np.pi, 25.0], [20, 20])
    bench_rbf_case("400 centres (20x20)", pendulum)
    arm7 = RbfGrid([-1.2, -0.8, -1.2, -0.8], [1.2, 0.8, 1.2, 0.8], 7)
    bench_rbf_case("2401 centres (7x7x7x7)", arm7)
    bench_heat_map(pendulum)


# -- LSTD -----------------------------------------------------------------------------------
TRIAL = 100  # steps per trial of the batched mode


def naive_lstd_stepper(Phi: np.ndarray, R: np.ndarray) -> Callable[[], None]:
    """One LSTD step the naive way: ``A += outer(e, u)`` and a fresh ``np.linalg.solve``."""
    n = Phi.shape[1]
    state = {"A": 0.5 * np.eye(n), "b": np.zeros(n), "e": np.zeros(n), "k": 0}

    def step() -> None:
        i = state["k"] % TRIAL
        state["k"] += 1
        e = state["e"] = 0.3 * state["e"] + Phi[i]
        state["A"] += np.outer(e, Phi[i] - 0.97 * Phi[i + 1])
        state["b"] += e * R[i]
        np.linalg.solve(state["A"], state["b"])

    return step


def lstd_stepper(critic: LstdCritic, Phi: np.ndarray, R: np.ndarray) -> Callable[[], None]:
    counter = [0]

    def step() -> None:
        i = counter[0] % TRIAL
        counter[0] += 1
        critic.update(Phi[i], R[i], Phi[i + 1])

    return step


def bench_lstd_case(f: RbfGrid) -> None:
    n = f.n_features
    lo, hi = f.grid.low, f.grid.high
    S = RNG.uniform(0.8 * lo, 0.8 * hi, size=(TRIAL + 1, f.dim))
    Phi = f(S)
    R = -np.sum(S**2, axis=1)
    big = n > 1000
    t_naive = per_call(naive_lstd_stepper(Phi, R), 2 if big else 20, repeat=2)
    rec = LstdCritic(f, mode="per_step", cond_warn=None)
    t_rec = per_call(lstd_stepper(rec, Phi, R), 6 if big else 200, repeat=2 if big else 3)
    row(f"per-step update, n={n}", t_rec, t_naive)

    bat = LstdCritic(f, mode="batched", cond_warn=None)
    record = lstd_stepper(bat, Phi, R)

    def bat_trial() -> None:
        for _ in range(TRIAL):
            record()
        bat.end_trial()  # one GEMM into A, LU solve, dgecon condition estimate

    t_trial = per_call(bat_trial, 1, repeat=2 if big else 3)
    t_record = per_call(record, 50 if big else 400)
    row(f"batched: record one step, n={n}", t_record, t_naive)
    row(f"batched: {TRIAL}-step trial, amortised, n={n}", t_trial / TRIAL, t_naive)
    solve_ms = 1e3 * (t_trial - TRIAL * t_record)
    print(f"  {'':<44} (end-of-trial GEMM + LU solve {solve_ms:.1f} ms)")
    # agreement of the two modes on the same data after one trial
    a = LstdCritic(f, mode="per_step", cond_warn=None)
    c = LstdCritic(f, mode="batched", cond_warn=None)
    for i in range(TRIAL):
        a.update(Phi[i], R[i], Phi[i + 1])
        c.update(Phi[i], R[i], Phi[i + 1])
    a.end_trial()
    c.end_trial()
    rel = np.abs(a.theta - c.theta).max() / np.abs(c.theta).max()
    print(f"  {'':<44} (recursive vs batched theta: rel. diff {rel:.1e}, cond_1(A) {c.cond:.2g})")


def bench_lstd() -> None:
    header("LSTD(lambda), dense normalised RBF features (gamma 0.97, lambda 0.3, q 0.5)")
    arm = ([-1.2, -0.8, -1.2, -0.8], [1.2, 0.8, 1.2, 0.8])
    bench_lstd_case(RbfGrid(*arm, [5, 3, 5, 3]))  # n = 225, Table 6-4
    bench_lstd_case(RbfGrid([-np.pi, -25.0], [np.pi, 25.0], [20, 20]))  # n = 400
    bench_lstd_case(RbfGrid(*arm, [7, 7, 7, 7]))  # n = 2401, section 7-2-2


# -- LLR ------------------------------------------------------------------------------------
def naive_llr(X: np.ndarray, Y: np.ndarray, w: np.ndarray, q: np.ndarray, K: int) -> np.ndarray:
    dist = []
    for i in range(X.shape[0]):  # the Python loop over the memory
        d = (X[i] - q) * w
        dist.append(float(d @ d))
    idx = np.argsort(dist)[:K]
    A = np.hstack([X[idx], np.ones((K, 1))])
    return np.linalg.lstsq(A, Y[idx], rcond=None)[0]


def bench_llr_case(X: np.ndarray, Y: np.ndarray, w: np.ndarray, K: int) -> None:
    N = X.shape[0]
    model = LocalLinearModel(6, 4, N, K, scaling=w, replacement="oldest")
    for x, y in zip(X, Y, strict=True):
        model.add(x, y)
    q = RNG.normal(size=6)
    assert np.allclose(naive_llr(X, Y, w, q, K).T, model.query(q).beta, atol=1e-8)
    row(
        f"query N={N}, K={K}",
        per_call(lambda: model.query(q), 1000),
        per_call(lambda: naive_llr(X, Y, w, q, K), 3, repeat=2),
    )


def bench_llr() -> None:
    header("LLR query, 6 inputs -> 4 outputs (arm process model, diag(W) of Table 6-4)")
    w = np.array([1.0, 0.05, 1.0, 0.05, 5.0, 5.0])
    for N in (2000, 5000):
        X = RNG.normal(size=(N, 6))
        Y = np.tanh(X[:, :4]) + 0.1 * X[:, 4:5]
        for K in (30, 80):
            bench_llr_case(X, Y, w, K)


def main() -> None:
    t0 = time.perf_counter()
    print(f"numpy {np.__version__}, OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}")
    bench_rbf()
    bench_lstd()
    bench_llr()
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
