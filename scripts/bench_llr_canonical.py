"""What a compiled LLR fit with a canonical neighbour order would buy, measured (issue 18).

    python scripts/bench_llr_canonical.py [--agents vgbp-td,vgbp-lstd,vgbp-llr,mlac]
                                          [--trials 15] [--rounds 3] [--queries 2000]
                                          [--curve-trials 30]

The LLR agents' remaining gap to the issue's goal (agent + env >= 0.5 of the env alone) is
NumPy call overhead around the calls that decide their bits (``scripts/bench_floors.py``),
so a faster fit must change the curves once. This script measures the alternative left to
the goal's owner instead of estimating it; nothing in ``lrsel`` uses it.

The alternative (``_canonical_fit_py``, compiled: one loop per query):

* direct scaled distances ``Σ_j (w_j x_ij - w_j x_j)²``, the periodic differences wrapped,
  column by column over the memory's scaled copy, instead of ``‖W x_i‖² - 2 (W x_i)·(W x)``
  (no cancellation, no BLAS gemv);
* the K nearest kept sorted by (distance, slot) while the distances are scanned: the set
  of ``argpartition`` up to ties, in an order that depends on the data only (not on
  NumPy's selection algorithm, which differs between CPUs);
* the current fit's system, ``dgelsy`` call, intercept and slopes
  (:func:`lrsel.kernels.llr_lstsq`), then ``β_b = y - β_x x`` and the residuals, in the same
  compiled call.

Four measurements:

1. **Agreement**, on the process model's memory of a VGBP-TD pendulum agent after 30
   trials (seed 0), queried at its stored states with the agent's query action: the share
   of queries whose neighbour sets are equal, and the largest relative difference of ŷ
   and β where they are (the same least-squares problem with the rows in another order).
2. **Per fit**, CPU µs of ``LocalLinearModel._fit`` (with residuals, as the process model
   queries) against the canonical fit on those queries.
3. **In the agents**, paired ratios as ``scripts/bench_agents.py`` prints them (median over
   ``--rounds`` of the CPU ratio to a zero-agent run made just before), for each agent as
   it is and with every full-rank fit of sufficient memory replaced by the canonical one
   (other fits: empty, ridge, K >= size, keep the current code). Their curves may differ
   from the committed ones, so their last-trial returns are printed beside (one
   repetition each: a sanity check, not a comparison of learning).
4. **Curves**, per agent and task over ``--curve-trials`` trials (seed 0): how many trials'
   returns are identical, the largest relative difference and the first trial beyond 1e-9
   (the issue's bound for a changed summation order); and, run beside the current fit on
   every query, how many fits choose another neighbour set and how many of these are exact
   ties at the K-th distance (equal inputs, e.g. the state every trial starts in), which
   ``argpartition`` and the canonical order break differently.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from lrsel import kernels  # noqa: E402
from lrsel.agents import agent_class  # noqa: E402
from lrsel.errors import UserError  # noqa: E402
from lrsel.experiment import RunConfig, new_agent, repetition, run_repetition  # noqa: E402
from lrsel.llr import LocalLinearModel  # noqa: E402
from lrsel.spec import load_spec  # noqa: E402

TASKS = ("pendulum-swingup", "arm-regulator")
LLR_AGENTS = ("vgbp-td", "vgbp-lstd", "vgbp-llr", "mlac")


def _canonical_fit_py(
    X, Xw, Y, size, x, scaling, periodic, periods, dist, near_d, idx,
    A, Aw, Yn, Yf, jpvt, work, ints, rcond, y, beta, resid,
):  # fmt: skip
    """The canonical fit of one query (compiled by :func:`compiled`); returns the rank.

    ``dist`` (N,) and ``near_d`` (K,) are scratch (the memory's and the K nearest
    distances), ``idx`` (K,) receives the neighbours sorted by (distance, slot); ``A`` ... ``beta``
    as :func:`lrsel.kernels.llr_lstsq`, which also writes ``beta[:, n]`` and the residuals
    ``resid`` (K, m) here, at full rank."""
    n, m, K = x.shape[0], Y.shape[1], idx.shape[0]
    for i in range(size):
        dist[i] = 0.0
    for j in range(n):  # column by column over the scaled inputs W x_i (Fortran order)
        q = x[j] * scaling[j]
        if not periodic[j]:
            for i in range(size):
                z = Xw[i, j] - q
                dist[i] += z * z
            continue
        p = periods[j] * scaling[j]  # |z| wrapped to [0, P/2]; fmod only if needed (a
        wide = False  # call in the loop keeps it scalar)
        for i in range(size):
            wide |= abs(Xw[i, j] - q) >= p
        if wide:
            for i in range(size):
                d = np.fmod(abs(Xw[i, j] - q), p)
                s = p - d
                dist[i] += (s if s < d else d) ** 2
        else:
            for i in range(size):
                d = abs(Xw[i, j] - q)
                s = p - d
                dist[i] += (s if s < d else d) ** 2
    count = 0  # the K nearest so far, sorted by (distance, slot): an insertion shifts
    for i in range(size):  # about K/2 entries, with one hard-to-predict branch
        d2 = dist[i]
        if count == K:
            if not d2 < near_d[K - 1]:  # an equal distance has the larger slot: not kept
                continue
            c = K - 1
        else:
            c = count
            count += 1
        while c > 0 and near_d[c - 1] > d2:
            near_d[c], idx[c] = near_d[c - 1], idx[c - 1]
            c -= 1
        near_d[c], idx[c] = d2, i
    rank = kernels.llr_lstsq(
        A, Aw, Yn, Yf, X, Y, idx, x, periodic, periods, scaling, jpvt, work, ints, rcond, y, beta
    )  # the current fit's system, dgelsy, ŷ and slopes
    if rank < n + 1:
        return rank
    for i in range(m):
        b = y[i]
        for j in range(n):
            b -= beta[i, j] * x[j]
        beta[i, n] = b
    for r in range(K):
        for i in range(m):
            v = Yn[r, i]
            for j in range(n + 1):
                v -= A[r, j] * Yf[j, i]
            resid[r, i] = v
    return rank


_COMPILED = None


def compiled():
    """The canonical fit compiled (after lrsel's kernels, whose first call registers the
    compiled ``dgelsy``)."""
    global _COMPILED
    if _COMPILED is None:
        import numba

        kernels.clipped_noisy(np.zeros(1), np.zeros(1), np.zeros(1), np.ones(1))
        _COMPILED = numba.njit(nogil=True, error_model="numpy")(_canonical_fit_py)
    return _COMPILED


class CanonicalFits:
    """Replaces ``LocalLinearModel._fit`` by the canonical fit where it applies (a context
    manager); the current code answers the other cases."""

    def __init__(self) -> None:
        self.original = LocalLinearModel._fit
        self.fit = compiled()
        self.answered = self.passed = 0

    def _scratch(self, model: LocalLinearModel, K: int) -> tuple:
        """Buffers of the fits of ``model`` with K neighbours, kept on the model (the memory's
        distances under the key ``"dist"``)."""
        store = model.__dict__.setdefault("_canonical_scratch", {})
        if "dist" not in store:
            store["dist"] = np.empty(model.memory.capacity)
        if K not in store:
            n, m = model.input_dim, model.output_dim
            lw = model._lwork_for(K, n + 1, m)
            store[K] = (
                np.empty(K),
                np.empty((K, n + 1), order="F"), np.empty((K, n + 1), order="F"),
                np.empty((K, m)), np.empty((K, m), order="F"),
                np.zeros(n + 1, dtype=np.int32), np.empty(lw),
                np.array([K, n + 1, m, K, K, 0, lw, 0], dtype=np.int32),
                np.array([model.rcond]),
            )  # fmt: skip
        return store[K]

    def __call__(self, model: LocalLinearModel, x: np.ndarray, residuals: bool = False):
        mem, n, m = model.memory, model.input_dim, model.output_dim
        K = min(model.k, mem.size)
        if not (n + 1 <= K < mem.size):
            self.passed += 1
            return self.original(model, x, residuals)
        near_d, A, Aw, Yn, Yf, jpvt, work, ints, rcond = self._scratch(model, K)
        dist = model._canonical_scratch["dist"]
        idx, y, beta = np.empty(K, dtype=np.intp), np.empty(m), np.empty((m, n + 1))
        resid = np.empty((K, m))
        rank = self.fit(
            mem.X, mem._Xw, mem.Y, mem.size, x, mem.scaling, mem._periodic, mem.periods, dist,
            near_d, idx, A, Aw, Yn, Yf, jpvt, work, ints, rcond, y, beta, resid,
        )  # fmt: skip
        if rank < n + 1:
            self.passed += 1
            return self.original(model, x, residuals)
        self.answered += 1
        return model._result(y, beta, idx, "lstsq", resid if residuals else None)

    def __enter__(self) -> CanonicalFits:
        fits = self

        def patched(model, x, residuals=False):
            return fits(model, x, residuals)

        LocalLinearModel._fit = patched
        return self

    def __exit__(self, *exc) -> None:
        LocalLinearModel._fit = self.original


def trained_model(trials: int):
    """The LLR of a VGBP-TD pendulum agent's process model after ``trials`` trials (seed 0),
    and queries at its stored states with the agent's query action."""
    spec = load_spec("pendulum-swingup")
    params = agent_class("vgbp-td").resolve_params(spec)
    config = RunConfig("pendulum-swingup", "vgbp-td", params, trials=trials, seed=0)
    agent = new_agent(config, 0)
    repetition(config, 0, agent=agent)
    model = agent.model
    mem = model.llr.memory
    states = mem.X[: mem.size, : model.n]
    queries = np.hstack([states, np.broadcast_to(agent._query_action, (mem.size, model.m))])
    return model.llr, np.ascontiguousarray(queries)


def agreement(llr: LocalLinearModel, queries: np.ndarray) -> tuple[float, float, int]:
    """(share of equal neighbour sets, largest relative difference of ŷ and β where the sets
    are equal, queries compared)."""
    canonical = CanonicalFits()
    same, worst = 0, 0.0
    for x in queries:
        ref = llr._fit(x, residuals=True)
        new = canonical(llr, x, residuals=True)
        if set(ref.indices.tolist()) != set(new.indices.tolist()):
            continue
        same += 1
        for a, b in ((ref.y, new.y), (ref.beta, new.beta)):
            scale = max(float(np.abs(a).max()), 1e-300)
            worst = max(worst, float(np.abs(a - b).max()) / scale)
    return same / len(queries), worst, len(queries)


def per_fit(llr: LocalLinearModel, queries: np.ndarray, rounds: int = 5) -> tuple[float, float]:
    """CPU µs per fit (best of ``rounds`` passes over the queries): current, canonical."""
    canonical = CanonicalFits()

    def best(fn) -> float:
        fn(queries[0])
        t = np.inf
        for _ in range(rounds):
            t0 = time.process_time()
            for x in queries:
                fn(x)
            t = min(t, (time.process_time() - t0) / len(queries))
        return t * 1e6

    return best(lambda x: llr._fit(x, True)), best(lambda x: canonical(llr, x, True))


def rate(task: str, agent: str, trials: int) -> tuple[float, float]:
    """(control steps per CPU second over trials 1 .. T-1, return of the last trial)."""
    params = agent_class(agent).resolve_params(load_spec(task))
    marks: list[float] = []
    rows = run_repetition(
        RunConfig(task, agent, params, trials=trials), 0,
        on_trial=lambda: marks.append(time.process_time()),
    )  # fmt: skip
    return sum(r[3] for r in rows[1:]) / (marks[-1] - marks[0]), float(rows[-1][1])


def in_agents(agents: list[str], trials: int, rounds: int) -> None:
    print(
        f"\n## in the agents: {trials} trials, paired ratio to the zero agent (median of"
        f" {rounds} rounds), last-trial return of the last round"
    )
    print(f"{'task':<18} {'agent':<10} {'as is':>7} {'canonical':>10} {'return as is':>13}"
          f" {'canonical':>10} {'fits answered':>14}")  # fmt: skip
    for task in TASKS:
        for agent in agents:
            now, new, shares = [], [], []
            ret_now = ret_new = float("nan")
            for _ in range(rounds):
                zero, _ = rate(task, "zero", trials)
                r, ret_now = rate(task, agent, trials)
                now.append(r / zero)
                zero, _ = rate(task, "zero", trials)
                with CanonicalFits() as fits:
                    r, ret_new = rate(task, agent, trials)
                new.append(r / zero)
                shares.append(fits.answered / max(fits.answered + fits.passed, 1))
            print(
                f"{task:<18} {agent:<10} {np.median(now):>7.2f} {np.median(new):>10.2f}"
                f" {ret_now:>13.1f} {ret_new:>10.1f} {min(shares):>13.0%}",
                flush=True,
            )


class Lockstep:
    """Runs the current fit and, beside it, the canonical one on every query the current
    code answers (a context manager): the run follows the current code; counted are the
    fits, those whose neighbour sets differ, and among these the exact ties (every slot in
    one set only lies at the K-th smallest distance)."""

    def __init__(self) -> None:
        self.canonical = CanonicalFits()
        self.fits = self.differ = self.ties = 0

    def __call__(self, model: LocalLinearModel, x: np.ndarray, residuals: bool = False):
        ref = self.canonical.original(model, x, residuals)
        new = self.canonical(model, x, residuals)
        self.fits += 1
        only = set(ref.indices.tolist()) ^ set(new.indices.tolist())
        if only:
            self.differ += 1
            near_d = self.canonical._scratch(model, new.indices.size)[0]  # sorted distances
            dist = model._canonical_scratch["dist"]
            self.ties += all(dist[i] == near_d[-1] for i in only)
        return ref

    def __enter__(self) -> Lockstep:
        LocalLinearModel._fit = lambda model, x, residuals=False: self(model, x, residuals)
        return self

    def __exit__(self, *exc) -> None:
        LocalLinearModel._fit = self.canonical.original


def curves(agents: list[str], trials: int) -> None:
    print(
        f"\n## curves: {trials} trials, seed 0, as is against canonical; neighbour sets"
        " compared on every fit of the run as is"
    )
    print(f"{'task':<18} {'agent':<10} {'identical trials':>17} {'max rel. diff.':>15}"
          f" {'first > 1e-9':>13} {'sets differ':>12} {'exact ties':>11}")  # fmt: skip
    for task in TASKS:
        for agent in agents:
            params = agent_class(agent).resolve_params(load_spec(task))
            config = RunConfig(task, agent, params, trials=trials)
            with Lockstep() as lockstep:
                now = np.array([r[1] for r in run_repetition(config, 0)])
            with CanonicalFits():
                new = np.array([r[1] for r in run_repetition(config, 0)])
            rel = np.abs(new - now) / np.maximum(np.abs(now), 1e-300)
            beyond = np.flatnonzero(rel > 1e-9)
            first = str(int(beyond[0])) if beyond.size else "-"
            print(
                f"{task:<18} {agent:<10} {int((now == new).sum()):>11} of {trials:<3}"
                f" {rel.max():>15.1e} {first:>13} {lockstep.differ:>5} of {lockstep.fits:<5}"
                f" {lockstep.ties:>11}",
                flush=True,
            )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog="Needs numba (the 'fast' extra). CPU time, one BLAS thread.",
    )
    parser.add_argument("--agents", default=",".join(LLR_AGENTS),
                        help="comma-separated LLR agents for the in-agent section")  # fmt: skip
    parser.add_argument("--trials", type=int, default=15, help="trials per measured run")
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds per case")
    parser.add_argument("--queries", type=int, default=2000, help="queries of sections 1-2")
    parser.add_argument("--curve-trials", type=int, default=30, help="trials of section 4")
    args = parser.parse_args()
    agents = [a for a in args.agents.split(",") if a]
    for name, value, least in (("trials", args.trials, 2), ("rounds", args.rounds, 1),
                               ("queries", args.queries, 1),
                               ("curve-trials", args.curve_trials, 1)):  # fmt: skip
        if value < least:
            parser.exit(2, f"bench_llr_canonical: --{name} must be >= {least}, got {value}\n")
    bad = [a for a in agents if a not in LLR_AGENTS]
    if bad or not agents:
        parser.exit(2, f"bench_llr_canonical: --agents: expected some of"
                       f" {', '.join(LLR_AGENTS)}, got {args.agents!r}\n")  # fmt: skip
    if not kernels.ENABLED:
        parser.exit(2, "bench_llr_canonical: needs numba (pip install 'lrsel[fast]'), and"
                       " LRSEL_NUMBA unset or 1\n")  # fmt: skip
    try:
        llr, queries = trained_model(30)
        queries = queries[np.random.default_rng(0).permutation(len(queries))[: args.queries]]
        share, worst, count = agreement(llr, queries)
        print(f"## agreement on {count} queries of a full {llr.memory.size}-sample pendulum"
              f" memory (K = {llr.k}): equal neighbour sets {share:.1%}, where equal ŷ and β"
              f" within {worst:.1e} relative")  # fmt: skip
        now, new = per_fit(llr, queries)
        print(f"## per fit (with residuals): current {now:.1f} µs, canonical {new:.1f} µs"
              f" ({now - new:.1f} µs less)")  # fmt: skip
        in_agents(agents, args.trials, args.rounds)
        curves(agents, args.curve_trials)
    except KeyboardInterrupt:
        print("bench_llr_canonical: interrupted (the rows above are complete)", file=sys.stderr)
        raise SystemExit(130) from None
    except UserError as exc:
        parser.exit(2, f"bench_llr_canonical: {exc}\n")


if __name__ == "__main__":
    main()
