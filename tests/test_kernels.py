"""The fused kernels (lrsel.kernels) give the NumPy path's results bit for bit.

Every block is run twice on the same random inputs, once with the kernels and once with
``kernels.ENABLED = False`` (the NumPy code, the reference), and the outputs are compared
with ``np.array_equal``: the kernels perform the same IEEE operations in the same order, so
anything short of identity is a bug. Without numba installed the kernel path runs the same
loops as plain Python, so these tests never need numba to be meaningful.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lrsel import kernels
from lrsel.agents import agent_class
from lrsel.critics import LstdCritic
from lrsel.experiment import RunConfig, run_repetition
from lrsel.features import RbfGrid
from lrsel.llr import LocalLinearModel
from lrsel.process_model import ProcessModel
from lrsel.spec import load_spec

RNG = np.random.default_rng(18)


KERNELS = [name for name in kernels.__all__ if name not in ("ENABLED", "KernelSet")]


@pytest.fixture
def loops(kernel_loops):
    """Run the kernels compiled (numba, when installed) or as the plain Python loops."""
    return kernel_loops(kernels)


def both_paths(monkeypatch, make, run):
    """``run(make())`` with the kernels and with the NumPy path: (kernel result, reference)."""
    out = []
    for enabled in (True, False):
        monkeypatch.setattr(kernels, "ENABLED", enabled)
        out.append(run(make()))
    return out


def assert_identical(got, ref):
    if isinstance(ref, (tuple, list)):
        assert len(got) == len(ref)
        for g, r in zip(got, ref, strict=True):
            assert_identical(g, r)
    elif ref is None or isinstance(ref, str):
        assert got == ref
    else:
        g, r = np.asarray(got), np.asarray(ref)
        assert g.shape == r.shape and g.dtype == r.dtype
        assert np.array_equal(g, r, equal_nan=True), np.abs(g - r).max()


# -- LLR ------------------------------------------------------------------------------------
def fit_fields(fit):
    return (fit.y, fit.beta, fit.blocks, fit.indices, fit.status, fit.residuals)


def llr_session(periods, n_in, n_out, capacity, k, replacement, inputs, queries):
    """Fill a model sample by sample, querying after each insertion; every fit's fields."""

    def make():
        return LocalLinearModel(
            n_in,
            n_out,
            capacity,
            k,
            scaling=RNG_W[:n_in],
            input_blocks=(n_in - 1, 1),
            replacement=replacement,
            periods=periods,
        )

    def run(model):
        out = [fit_fields(model.query(queries[0], residuals=True))]  # empty memory
        for x, q in zip(inputs, queries, strict=True):
            y = np.sin(x[:n_out]) + 0.1 * x[-1]
            model.add(x, y)
            out.append(fit_fields(model.query(q, residuals=True)))
            out.append(fit_fields(model.query(q)))
            out.append(model.memory.nearest(q.copy(), k))
        out.append((model.memory.X, model.memory.Y, model.memory.score))
        return out

    return make, run


RNG_W = np.array([1.0, 0.1, 0.7, 0.05, 5.0, 2.0])


@pytest.mark.parametrize("replacement", ["redundancy", "oldest"])
@pytest.mark.parametrize(
    "periods",
    [
        [2 * math.pi, None, None],  # the pendulum's [θ, ω, u]
        [2 * math.pi, 3.0, None],  # two periodic inputs
        None,
    ],
)
def test_llr_fits_match_reference_while_filling_past_capacity(
    monkeypatch, loops, periods, replacement
):
    # capacity 40, k 12: K > stored samples at first (all used), then a partly filled memory
    # (empty slots at +inf), then full with replacement; queries far outside one period
    # exercise the wrap (fmod of differences larger than the period)
    n = 60
    X = RNG.uniform(-3.2, 3.2, size=(n, 3))
    X[::7, 0] += RNG.choice([-2, 2], size=X[::7].shape[0]) * 2 * math.pi
    X[5] = X[4]  # a duplicate input: rank-deficient neighbourhoods early on (ridge fallback)
    Q = RNG.uniform(-10, 10, size=(n, 3))
    make, run = llr_session(periods, 3, 2, 40, 12, replacement, X, Q)
    got, ref = both_paths(monkeypatch, make, run)
    assert_identical(got, ref)
    statuses = {f[4] for f in ref if isinstance(f, tuple) and len(f) == 6}
    assert statuses == {"empty", "ridge", "lstsq"}


def test_llr_arm_process_model_matches_reference(monkeypatch, loops):
    # 6 inputs, 4 outputs, K = 80 > samples for the first 80 insertions, no periodic input
    X = RNG.normal(size=(150, 6))
    Q = RNG.normal(size=(150, 6))
    make, run = llr_session(None, 6, 4, 120, 80, "redundancy", X, Q)
    got, ref = both_paths(monkeypatch, make, run)
    assert_identical(got, ref)


@pytest.mark.parametrize("auto", [(), ("k",)])
def test_process_model_samples_match_reference(monkeypatch, loops, auto):
    # pendulum-like transitions, a fifth of them across θ = ±π (s' − s is wrapped), more
    # than the capacity (replacement by the redundancy rule), each stored with the fit made
    # at s for a query action, as VGBP does; with and without online selection of K
    n = 300
    S = np.column_stack([RNG.uniform(-math.pi, math.pi, n), RNG.uniform(-8, 8, n)])
    S[::5, 0] = RNG.choice([-1, 1], size=S[::5].shape[0]) * (math.pi - 1e-3)
    A = RNG.uniform(-3, 3, size=(n, 1))
    S2 = S + RNG.normal(scale=[0.05, 0.3], size=(n, 2))
    S2[:, 0] = (S2[:, 0] + math.pi) % (2 * math.pi) - math.pi  # the measured, wrapped θ'

    def make():
        return ProcessModel(2, 1, 120, 10, [1.0, 0.1, 1.0], [True, False], auto=auto,
                            select_every=40)  # fmt: skip

    def run(model):
        out = []
        for s, a, s2 in zip(S, A, S2, strict=True):
            fit = model.local(s, np.zeros(1))[3]
            model.add(s, a, s2, fit)
            out.append(fit_fields(fit))
        mem = model.llr.memory
        out.append((mem.X, mem.Y, mem.score, mem._Xw, mem._sqn, model.llr.k))
        return out

    got, ref = both_paths(monkeypatch, make, run)
    assert_identical(got, ref)
    Y = ref[-1][1]
    assert np.abs(Y[:, 0]).max() <= math.pi  # increments wrapped
    assert np.abs(Y[:, 0]).max() < 0.5  # ... to the short way round, across the wrap too


def test_memory_row_writes_match_reference(monkeypatch, loops):
    # MLAC's actor write: Y[idx] = clip(Y[idx] + Δ) with the box as arrays; repeated slots
    # (each gets Δ once, from the row before the write), NaN outputs and a NaN bound,
    # values far outside the box; a slot past the stored ones is refused with nothing written
    Y0 = RNG.normal(scale=3.0, size=(30, 2))
    steps = RNG.normal(scale=2.0, size=(40, 2))
    indices = [RNG.integers(0, 25, size=RNG.integers(0, 12)) for _ in range(40)]
    indices[5] = np.array([4, 4, 9, 4])
    low, high = np.array([-1.0, -2.0]), np.array([1.5, np.inf])
    bounds = [(low, high)] * 39 + [(low, np.array([1.5, np.nan]))]

    def make():
        from lrsel.llr import SampleMemory

        mem = SampleMemory(30, 1, 2)
        for y in Y0[:25]:
            mem.add(np.zeros(1), y)
        mem.Y[3, 1] = np.nan  # (add refuses it; an owner's write may produce one)
        return mem

    def run(mem):
        out = []
        for idx, step, b in zip(indices, steps, bounds, strict=True):
            mem.move_outputs(step, idx, bounds=b)
            out.append(mem.Y.copy())
        with pytest.raises(ValueError, match="stored slots"):
            mem.move_outputs(steps[0], np.array([2, 25]), bounds=(low, high))
        out.append(mem.Y.copy())
        return out

    got, ref = both_paths(monkeypatch, make, run)
    assert_identical(got, ref)
    final = ref[-2]
    assert np.isnan(final[3, 1])
    assert (final[:25, 0] >= -1.0).all() and (final[:25, 0] <= 1.5).all()
    np.testing.assert_array_equal(ref[-1], final)  # the refused write changed nothing


def test_llr_k_equal_to_size_and_design_matrix(monkeypatch, loops):
    X = RNG.uniform(-3, 3, size=(10, 3))

    def make():
        periods = [2 * math.pi, None, None]
        model = LocalLinearModel(3, 1, 10, 10, scaling=[1, 0.1, 1], periods=periods)
        for x in X:
            model.add(x, x[:1])
        return model

    q = np.array([3.1, 0.0, -1.0])
    idx = np.array([9, 0, 4, 4, 7])

    def run(model):
        return fit_fields(model.query(q, residuals=True)), model._design(q, idx)

    got, ref = both_paths(monkeypatch, make, run)
    assert_identical(got, ref)
    assert got[0][3].tolist() == list(range(10))  # k == size: every sample, in slot order


# -- RBF ------------------------------------------------------------------------------------
GRIDS = {
    "pendulum 20x20": RbfGrid([-math.pi, -25], [math.pi, 25], [20, 20]),
    "periodic theta": RbfGrid([-math.pi, -25], [math.pi, 25], [20, 20], periodic=[True, False]),
    "arm 5x3x5x3 (ragged)": RbfGrid([-1.2, -0.8, -1.2, -0.8], [1.2, 0.8, 1.2, 0.8], [5, 3, 5, 3]),
    "arm 7^4": RbfGrid([-1.2, -0.8, -1.2, -0.8], [1.2, 0.8, 1.2, 0.8], 7),
    "1-D": RbfGrid(-1.0, 1.0, 9, neighbour_height=0.3),
}


@pytest.mark.parametrize("name", GRIDS)
@pytest.mark.parametrize("batch", [1, 17])
def test_rbf_phi_and_jacobian_match_reference(monkeypatch, loops, name, batch):
    f = GRIDS[name]
    span = f.grid.high - f.grid.low
    S = f.grid.low + span * RNG.uniform(-0.3, 1.3, size=(batch, f.dim))
    S[0] = f.grid.low  # on a centre
    if batch > 1:
        S[1] = f.grid.high + 50 * span  # far outside: the shifted-exponent path
        S[2] = f.grid.low - 3 * span  # several periods away along a periodic axis

    def run(_):
        return f._phi(S), f._phi_jac(S), f(S[0]), f.phi_and_jacobian(S[0])

    got, ref = both_paths(monkeypatch, lambda: None, run)
    assert_identical(got, ref)
    np.testing.assert_allclose(ref[0].sum(axis=1), 1.0, rtol=1e-12)  # partition of unity


def test_jacobian_dot_sums_in_einsums_order(loops):
    """θᵀ ∂φ/∂s of a batch: the kernel against ``np.einsum("bnd,n->bd")`` bit for bit for
    d ≥ 2, over random shapes and magnitudes (cancellation included), zeros and a
    non-contiguous Jacobian; d = 1 keeps einsum (which sums in another order there)."""
    from lrsel.critics.base import jacobian_dot

    for trial in range(600):
        B, n, d = int(RNG.integers(1, 8)), int(RNG.integers(1, 2500)), int(RNG.integers(1, 6))
        jac = RNG.standard_normal((B, n, d)) * np.exp(RNG.uniform(-20.0, 20.0, (B, n, d)))
        theta = RNG.standard_normal(n) * np.exp(RNG.uniform(-20.0, 20.0, n))
        if trial % 5 == 0:
            theta[RNG.random(n) < 0.3] = 0.0
            jac[:, RNG.random(n) < 0.3] = -0.0
        if trial % 7 == 0:
            jac = np.ascontiguousarray(np.swapaxes(jac, 0, 1)).swapaxes(0, 1)  # strided
        want = np.einsum("bnd,n->bd", jac, theta)
        got = jacobian_dot(jac, theta)
        assert got.shape == (B, d)
        assert np.array_equal(got, want) and np.array_equal(np.signbit(got), np.signbit(want))


@pytest.mark.parametrize("name", ["pendulum 20x20", "arm 5x3x5x3 (ragged)", "1-D"])
def test_critic_batch_queries_match_the_checked_ones(monkeypatch, loops, name):
    """``batch_values``/``batch_gradients`` (unchecked) give ``value``/``gradient``'s numbers,
    the batched gradient with the kernels gives the NumPy path's (einsum) numbers, and both
    agree with θᵀφ(s) and θᵀ∂φ/∂s of each state alone (the features' one-state path)."""
    f = GRIDS[name]
    critic = LstdCritic(f)
    critic.system.theta = RNG.standard_normal(f.n_features)  # any θ: queries only read it
    S = f.grid.low + (f.grid.high - f.grid.low) * RNG.uniform(-0.2, 1.2, size=(9, f.dim))

    def run(_):
        checked = critic.value(S), critic.gradient(S)
        return (critic.batch_values(S), critic.batch_gradients(S), *checked)

    got, ref = both_paths(monkeypatch, lambda: None, run)
    assert_identical(got, ref)
    assert_identical(got[:2], got[2:])
    th = critic.theta
    assert np.abs(th).max() > 0
    single = [f.phi_and_jacobian(s) for s in S]
    np.testing.assert_allclose(got[0], [phi @ th for phi, _ in single], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got[1], [jac.T @ th for _, jac in single], rtol=1e-12, atol=1e-12)


# -- LSTD -----------------------------------------------------------------------------------
@pytest.mark.parametrize("mode", ["batched", "per_step"])
def test_lstd_statistics_match_reference(monkeypatch, loops, mode):
    f = GRIDS["arm 5x3x5x3 (ragged)"]
    S = RNG.uniform(-1.5, 1.5, size=(301, 4))
    R = -np.sum(S**2, axis=1)

    def make():
        return LstdCritic(f, mode=mode, buffer_rows=64, block_trials=2, cond_warn=None)

    def run(critic):
        deltas = []
        for k in range(300):  # three 100-step trials, the buffer flushes mid-trial too
            deltas.append(critic.observe(S[k], R[k], S[k + 1], terminal=k == 150))
            if (k + 1) % 100 == 0:
                critic.end_trial()
        return np.array(deltas), critic.A, critic.b, critic.theta, critic.cond

    got, ref = both_paths(monkeypatch, make, run)
    assert_identical(got, ref)


# -- whole agents ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    "task, agent, overrides",
    [
        ("pendulum-swingup", "vgbp-lstd", {}),
        ("pendulum-swingup", "vgbp-llr", {}),
        ("pendulum-swingup", "vgbp-td", {"action_form": "next_state"}),
        ("arm-regulator", "vgbp-lstd", {}),
    ],
)
def test_learning_curves_identical_with_and_without_kernels(monkeypatch, task, agent, overrides):
    spec = load_spec(task)
    params = agent_class(agent).resolve_params(spec, overrides)
    config = RunConfig(task, agent, params, trials=3, seed=3)
    got, ref = both_paths(monkeypatch, lambda: config, lambda c: run_repetition(c, 0))
    assert [r[:6] for r in got] == [r[:6] for r in ref]  # all but the wall time


# the agent whose first trial runs a kernel, where it is not vgbp-lstd; td_step and
# lstd_record are called by the blocks but are not in __all__
NEXT_STATE = ("vgbp-lstd", {"action_form": "next_state"})
KERNEL_USERS = {
    "llr_design": ("vgbp-llr", None),
    "td_step": ("vgbp-td", None),
    "lstd_record": ("vac-lstd", None),
    "move_rows": ("mlac", None),
    "jacobian_dot": NEXT_STATE,
    "wrap_periodic": NEXT_STATE,
}


@pytest.mark.parametrize("name", KERNELS + ["td_step", "lstd_record"])
def test_every_kernel_is_used_by_its_block(kernel_used_by, name):
    # (llr_design serves the LLR critic's merge test)
    assert name in kernels.NAMES
    kernel_used_by(kernels, name, *KERNEL_USERS.get(name, ("vgbp-lstd", None)))
