"""The per-step floor of an agent: the operations that decide its results' bits, beside the env.

    python scripts/bench_floors.py [--agents vgbp-lstd,mlac] [--trials 20]

A bit-identical speed-up can remove Python and NumPy overhead, but not the operations whose
rounding the learning curves depend on and which are already single calls into compiled
libraries:
* the neighbour selection of every LLR fit (NumPy ``argpartition``, whose order sets the
  rows of the fit), the fit itself (LAPACK ``dgelsy``) and the distance product over the
  memory (BLAS ``gemv``);
* the LSTD matrices' LU factorisations (LAPACK ``getrf``, also of the Woodbury capacitance
  matrices), the solves with them (``getrs``) and the buffered rank-one terms added to A
  (BLAS ``dgemm``);
* the RBF profiles' exponentials (NumPy's ``exp``, whose last bit differs from libm's).
For each agent on each task this counts those calls per control step in one repetition
(seed 0, after a warm-up), times one call of each with the same shapes, and prints their
sum per step, the zero agent's step (the environment alone) and the ratio the agent could
reach if everything else cost nothing: ``env / (env + floor)``. Everything else the agent
does (small products, the kernels' loops, the Python between them) is left out, so the real
ceiling is lower. CPU time, one thread.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections import Counter  # noqa: E402

import numpy as np  # noqa: E402
import scipy.linalg  # noqa: E402
from scipy.linalg import lapack  # noqa: E402

from lrsel import kernels  # noqa: E402
from lrsel.agents import agent_class  # noqa: E402
from lrsel.errors import UserError  # noqa: E402
from lrsel.experiment import RunConfig, repetition  # noqa: E402
from lrsel.llr import LocalLinearModel  # noqa: E402
from lrsel.spec import load_spec  # noqa: E402

TASKS = ("pendulum-swingup", "arm-regulator")
DEFAULT_AGENTS = ("vgbp-lstd", "vgbp-td", "vgbp-llr", "mlac", "vac-lstd", "nac-lstd", "sac")


def _counting() -> list:
    """Patch targets ``(owner, attribute, signature(args, kwargs) -> tuple)`` of the library
    calls counted beside the LLR fits (looked up at call time by the blocks that use them)."""
    from scipy.linalg import blas

    from lrsel.features import rbf

    return [
        (scipy.linalg, "lu_factor", lambda a, k: ("getrf", a[0].shape[0])),
        (lapack, "dgetrf", lambda a, k: ("getrf", a[0].shape[0])),
        (scipy.linalg, "lu_solve", lambda a, k: ("getrs", a[0][0].shape[0], _cols(a[1]))),
        (lapack, "dgetrs", lambda a, k: ("getrs", a[0].shape[0], _cols(a[2]))),
        (blas, "dgemm", lambda a, k: ("dgemm", *a[1].shape, a[2].shape[1])),
        (rbf, "_exp", lambda a, k: ("exp", *a[0].shape)),
    ]


def _cols(b: np.ndarray) -> int:
    return 1 if b.ndim == 1 else b.shape[1]


def count_calls(task: str, agent: str, trials: int) -> tuple[Counter, int, float]:
    """(calls by signature, control steps, CPU s) of one repetition of ``agent``."""
    calls: Counter = Counter()
    fit = LocalLinearModel._fit

    def counted_fit(self, x, residuals=False):
        mem = self.memory
        k = min(self.k, mem.size)
        if 0 < k < mem.size:
            calls["argpartition", mem.capacity, k] += 1
            calls["gemv", mem.capacity, mem.input_dim] += 1
        if k >= mem.input_dim + 1:
            calls["dgelsy", k, mem.input_dim + 1, mem.output_dim] += 1
        return fit(self, x, residuals)

    def counted(fn, signature):
        def call(*args, **kwargs):
            calls[signature(args, kwargs)] += 1
            return fn(*args, **kwargs)

        return call

    params = agent_class(agent).resolve_params(load_spec(task))
    config = RunConfig(task, agent, params, trials=trials, seed=0)
    patches = [(owner, name, getattr(owner, name), sig) for owner, name, sig in _counting()]
    LocalLinearModel._fit = counted_fit
    for owner, name, fn, sig in patches:
        setattr(owner, name, counted(fn, sig))
    try:
        t0 = time.process_time()
        rows = repetition(config, 0).rows
        cpu = time.process_time() - t0
    finally:
        LocalLinearModel._fit = fit
        for owner, name, fn, _ in patches:
            setattr(owner, name, fn)
    return calls, sum(int(r[3]) for r in rows), cpu


def _compiled_dgelsy():
    """``kernels.dgelsy`` as the compiled fits call it (SciPy's wrapper without numba)."""
    if not kernels.ENABLED:
        return kernels.dgelsy
    import numba

    return numba.njit(
        lambda A, B, jpvt, rcond, work, ints: kernels.dgelsy(A, B, jpvt, rcond, work, ints)
    )


def per_call(fn, number: int = 300) -> float:
    """Best of 5 rounds, CPU seconds per call."""
    fn()
    best = np.inf
    for _ in range(5):
        t0 = time.process_time()
        for _ in range(number):
            fn()
        best = min(best, (time.process_time() - t0) / number)
    return best


def cost(signature: tuple, rng: np.random.Generator) -> float:
    """CPU seconds of one call with this signature, on random data of its shapes."""
    kind, *shape = signature
    if kind == "argpartition":
        n, k = shape
        d = rng.random(n)
        return per_call(lambda: np.argpartition(d, k - 1))
    if kind == "gemv":
        n, p = shape
        X, v, out = np.asfortranarray(rng.random((n, p))), rng.random(p), np.empty(n)
        return per_call(lambda: np.dot(X, v, out=out))
    if kind == "dgelsy":
        k, p, m = shape
        A, Y = np.asfortranarray(rng.random((k, p))), np.asfortranarray(rng.random((k, m)))
        lw = int(lapack.dgelsy_lwork(k, p, m, 1e-10)[0])
        jpvt, work, rcond = np.zeros(p, dtype=np.int32), np.empty(lw), np.array([1e-10])
        ints = np.array([k, p, m, k, k, 0, lw, 0], dtype=np.int32)
        Aw, Yw = np.empty_like(A, order="F"), np.empty_like(Y, order="F")
        solve = _compiled_dgelsy()

        def call():  # on fresh copies, as the fits do
            Aw[:], Yw[:], jpvt[:] = A, Y, 0
            solve(Aw, Yw, jpvt, rcond, work, ints)

        return per_call(call)
    if kind == "exp":
        Q, E = -rng.random(shape), np.empty(shape)
        return per_call(lambda: np.exp(Q, E))
    if kind == "dgemm":  # the flush: A += Uᵀ E with U, E (m, n), as the LSTD systems call it
        m, n, _ = shape
        from scipy.linalg import blas

        U, E, A = rng.random((m, n)), rng.random((m, n)), rng.random((n, n))
        return per_call(
            lambda: blas.dgemm(1.0, U, E, beta=1.0, c=A.T, trans_a=1, overwrite_c=1),
            number=max(3, 30000 // n),
        )
    n = shape[0]
    A = np.asfortranarray(rng.random((n, n)) + n * np.eye(n))
    if kind == "getrs":
        lu, piv, _ = lapack.dgetrf(A)
        b = rng.random((n, shape[1])) if shape[1] > 1 else rng.random(n)
        return per_call(lambda: lapack.dgetrs(lu, piv, b, trans=1))
    return per_call(lambda: lapack.dgetrf(A), number=max(3, 3000 // n))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--agents", default=",".join(DEFAULT_AGENTS), help="comma-separated registered agents"
    )
    parser.add_argument("--trials", type=int, default=20, help="trials per measured run")
    args = parser.parse_args()
    agents = args.agents.split(",")
    if args.trials < 1:
        parser.exit(2, f"bench_floors: --trials must be >= 1, got {args.trials}\n")
    for agent in agents:  # every name known before anything runs
        try:
            agent_class(agent)
        except UserError as exc:
            parser.exit(2, f"bench_floors: {exc}\n")
    try:
        report(agents, args.trials)
    except KeyboardInterrupt:
        print("bench_floors: interrupted (the rows above are complete)", file=sys.stderr)
        raise SystemExit(130) from None


def report(agents: list[str], trials: int) -> None:
    """One row per task and agent (see the module docstring)."""
    rng = np.random.default_rng(0)
    costs: dict[tuple, float] = {}
    print(f"{'task':<18} {'agent':<10} {'agent+env':>10} {'env':>7} {'floor':>7} "
          f"{'ratio now':>9} {'ceiling':>8}  floor by operation (µs per step)")  # fmt: skip
    for task in TASKS:
        count_calls(task, "zero", 2)  # warm-up: compiled kernels, caches
        _, steps, cpu = count_calls(task, "zero", trials)
        env = cpu / steps
        for agent in agents:
            count_calls(task, agent, 2)
            calls, steps, cpu = count_calls(task, agent, trials)
            parts: Counter = Counter()
            for sig, n in calls.items():
                if sig not in costs:
                    costs[sig] = cost(sig, rng)
                parts[sig[0]] += n * costs[sig] / steps
            floor = sum(parts.values())
            detail = ", ".join(f"{k} {v * 1e6:.0f}" for k, v in parts.most_common())
            print(
                f"{task:<18} {agent:<10} {cpu / steps * 1e6:>8.0f}µs {env * 1e6:>5.0f}µs "
                f"{floor * 1e6:>5.0f}µs {env / (cpu / steps):>9.2f} {env / (env + floor):>8.2f}"
                f"  {detail}"
            )


if __name__ == "__main__":
    main()
