"""The per-step fast paths of the critic side (RBF features, the LSTD step, the critics'
feature cache and the argument checks) give the reference results bit for bit.

The kernels of ``lrsel.kernels`` are compared with independent NumPy code performing the
same IEEE operations (``np.array_equal``: anything short of identity is a bug), and the
blocks with ``kernels.ENABLED`` on and off; every comparison runs with the kernels compiled
(numba, when installed) and as plain Python loops. The cache shortcuts (a cached state is
not validated again) must not change any result nor let bad input through.
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from lrsel import kernels
from lrsel.agents import agent_class
from lrsel.checks import as_vector
from lrsel.critics import LstdCritic, TdCritic
from lrsel.critics.lstd import LstdSystem
from lrsel.experiment import RunConfig, new_agent, repetition
from lrsel.features import RbfGrid
from lrsel.spec import load_spec

RNG = np.random.default_rng(1818)

GRIDS = {
    "pendulum 20x20": lambda: RbfGrid([-math.pi, -25], [math.pi, 25], [20, 20]),
    "periodic theta": lambda: RbfGrid(
        [-math.pi, -25], [math.pi, 25], [20, 20], periodic=[True, False]
    ),
    "arm 5x3x5x3 (ragged)": lambda: RbfGrid(
        [-1.2, -0.8, -1.2, -0.8], [1.2, 0.8, 1.2, 0.8], [5, 3, 5, 3]
    ),
    "1-D": lambda: RbfGrid(-1.0, 1.0, 9, neighbour_height=0.3),
}


@pytest.fixture
def loops(kernel_loops):
    """Run the kernels compiled (numba, when installed) or as the plain Python loops."""
    return kernel_loops(kernels)


def identical(got, ref) -> bool:
    got, ref = np.asarray(got), np.asarray(ref)
    return got.shape == ref.shape and got.dtype == ref.dtype and np.array_equal(got, ref)


def single_states(f: RbfGrid, count: int) -> list[np.ndarray]:
    """Random states around the grid plus the edge cases, one at a time."""
    span = f.grid.high - f.grid.low
    states = list(f.grid.low + span * RNG.uniform(-0.3, 1.3, size=(count, f.dim)))
    states += [
        f.grid.low.copy(),  # on a centre
        f.grid.high + 50 * span,  # far outside: every profile underflows, shifted path
        f.grid.low - 3 * span,  # several periods away along a periodic axis
        f.grid.low + 0.5 * span,
    ]
    return states


# -- the RBF kernels against NumPy ----------------------------------------------------------
@pytest.mark.parametrize("name", GRIDS)
def test_rbf_kernels_equal_the_numpy_operations(loops, name):
    f = GRIDS[name]()
    g = f.grid
    C, P = f._kernel_consts()
    S = np.stack(single_states(f, 13))
    D, Q = np.empty((len(S), g.dim, g._cpad.shape[1])), np.empty((len(S), g.dim, g._cpad.shape[1]))
    kernels.rbf_exponents(D, Q, S, C, P)
    # the NumPy path's operations (TensorGrid.displacement, RbfGrid._profiles)
    D_ref = S[:, :, None] - g._cpad
    per = g.periodic
    if per.any():
        p = g.period[per][None, :, None]
        D_ref[:, per] = (D_ref[:, per] + 0.5 * p) % p - 0.5 * p
    Q_ref = -((D_ref * D_ref) * f._half_inv_var + g._pad)
    assert identical(D, D_ref) and identical(Q, Q_ref)

    E = np.exp(Q)
    tot = E.sum(axis=2)
    keep = tot.min(axis=1) >= 1e-280  # the far-outside state needs the shifted path
    assert not keep.all() and keep.any()
    E, D, tot = E[keep], D[keep], tot[keep]
    E2, D2 = E.copy(), D.copy()
    assert kernels.rbf_normalise(E2, tot, D2, P, 1e-280)
    assert identical(E2, E / tot[:, :, None]) and identical(D2, D * f._inv_var)

    phi = np.empty((len(E), g.n_features))
    E3 = E.copy()
    assert kernels.rbf_phi(phi, E3, tot, g.count, 1e-280)
    assert identical(E3, E2) and identical(phi, g.outer(E2))

    ubar = np.einsum("bjk,bjk->bj", E2, D2)
    phi2, jac = np.empty_like(phi), np.empty((len(E), g.n_features, g.dim))
    kernels.rbf_outer(phi2, jac, E2, D2, ubar, g.count)
    jac_ref = ubar[:, None, :] - g.gather(D2)
    jac_ref *= phi[:, :, None]
    assert identical(phi2, phi) and identical(jac, jac_ref)


def test_rbf_normalise_writes_nothing_below_the_threshold(loops):
    E = RNG.uniform(size=(2, 3, 4))
    D = RNG.normal(size=(2, 3, 4))
    P = np.ones((4, 3))
    tot = np.ones((2, 3))
    tot[1, 2] = 1e-300
    E0, D0 = E.copy(), D.copy()
    assert not kernels.rbf_normalise(E, tot, D, P, 1e-280)
    assert not kernels.rbf_phi(np.empty((2, 6)), E, tot, np.array([1, 2, 3]), 1e-280)
    assert identical(E, E0) and identical(D, D0)
    assert kernels.rbf_normalise(E, tot, D, P, -np.inf)  # a threshold nothing is below


# -- the RBF grid: one state at a time, reused work arrays ------------------------------------
@pytest.mark.parametrize("name", GRIDS)
def test_single_states_match_the_numpy_path_and_results_stay_put(monkeypatch, loops, name):
    f = GRIDS[name]()
    states = single_states(f, 20)
    out = {}
    for enabled in (True, False):
        monkeypatch.setattr(kernels, "ENABLED", enabled)
        # every result kept while the next states are evaluated (as the critic's cache is)
        out[enabled] = [(f._phi(s[None]), *f._phi_jac(s[None])) for s in states]
    for got, ref in zip(out[True], out[False], strict=True):
        for g, r in zip(got, ref, strict=True):
            assert identical(g, r)
    phis = [p for p, _, _ in out[True]]
    assert len({id(p) for p in phis}) == len(phis)  # new arrays, never the work arrays
    for p in phis:
        np.testing.assert_allclose(p.sum(), 1.0, rtol=1e-12)  # partition of unity


def test_batches_and_single_states_agree_and_do_not_share_work_arrays(loops):
    f = GRIDS["arm 5x3x5x3 (ragged)"]()
    # no state far outside: one such state makes the whole batch use shifted exponents
    S = np.stack(single_states(f, 9)[:9] + [f.grid.low.copy()])
    phi_b, jac_b = f._phi_jac(S)
    assert f._work1 is None  # a batch works in arrays of its own
    f._phi(S[:1])
    work = f._work1
    for k, s in enumerate(S):
        phi, jac = f._phi_jac(s[None])
        assert identical(phi[0], phi_b[k]) and identical(jac[0], jac_b[k])
        assert identical(f._phi(s[None])[0], phi_b[k])
    assert f._work1 is work  # one set of work arrays for every single state
    assert all(not np.shares_memory(phi_b, w) for w in work)


def test_a_pickled_grid_drops_its_work_arrays_and_an_old_one_loads(loops):
    f = GRIDS["periodic theta"]()
    s = np.array([[3.0, -4.0]])
    ref = f._phi_jac(s)
    assert f._work1 is not None and f._consts is not None
    g = pickle.loads(pickle.dumps(f))
    assert "_work1" not in g.__dict__
    old = pickle.loads(pickle.dumps(f))
    del old.__dict__["_consts"]  # a file written before the packed constants existed
    for h in (g, old):
        for a, b in zip(h._phi_jac(s), ref, strict=True):
            assert identical(a, b)


# -- the LSTD step -----------------------------------------------------------------------------
@pytest.mark.parametrize("terminal", [False, True])
def test_lstd_step_kernel_equals_the_numpy_operations(loops, terminal):
    n, m = 37, 3
    e, phi, phi_next = RNG.uniform(size=(3, n))
    b = RNG.normal(size=n)
    E, U = np.full((5, n), np.nan), np.full((5, n), np.nan)
    decay, gamma, r = 0.3, 0.97, -1.7
    e_ref = e * decay + phi
    u_ref = phi.copy() if terminal else phi_next * -gamma + phi
    b_ref = b + r * e_ref
    u = np.empty(n)
    kernels.lstd_step(E, U, m, b, e, u, phi, phi_next, decay, gamma, r, terminal)
    assert identical(e, e_ref) and identical(u, u_ref) and identical(b, b_ref)
    assert identical(E[m], e_ref) and identical(U[m], u_ref)
    assert np.isnan(np.delete(E, m, axis=0)).all() and np.isnan(np.delete(U, m, axis=0)).all()


@pytest.mark.parametrize("recursive", [False, True])
def test_lstd_system_step_equals_record_of_the_trace(monkeypatch, loops, recursive):
    n = 30
    Phi = RNG.uniform(size=(121, n))
    R = RNG.normal(size=120)

    def run():
        system = LstdSystem(n, 0.5, 0.1, recursive, buffer_rows=16, cond_warn=None)
        e, u = np.zeros(n), np.empty(n)
        deltas = [
            system.step(e, u, Phi[k], Phi[k + 1], 0.65, 0.97, R[k], k % 41 == 40)
            for k in range(120)
        ]
        system.flush()
        return np.array(deltas), e, system.A, system.b, system.theta, system.steps

    monkeypatch.setattr(kernels, "ENABLED", True)
    got = run()
    monkeypatch.setattr(kernels, "ENABLED", False)
    ref = run()
    for g, r in zip(got, ref, strict=True):
        assert identical(g, r)
    # the reference is the documented recursion: e ← λe + φ, u = φ - γφ', record(e, u, r)
    system = LstdSystem(n, 0.5, 0.1, recursive, buffer_rows=16, cond_warn=None)
    e = np.zeros(n)
    for k in range(120):
        e = 0.65 * e + Phi[k]
        u = Phi[k].copy() if k % 41 == 40 else Phi[k] - 0.97 * Phi[k + 1]
        assert system.record(e, u, R[k]) == got[0][k]
    system.flush()
    assert identical(system.A, got[2]) and identical(system.b, got[3])


# -- the TD step -------------------------------------------------------------------------------
def test_td_step_kernel_equals_the_numpy_operations(loops):
    theta, e, phi = RNG.normal(size=(3, 41))
    decay, step = 0.65, -0.37
    e_ref = e * decay + phi
    theta_ref = theta + step * e_ref
    kernels.td_step(theta, e, phi, decay, step)
    assert identical(e, e_ref) and identical(theta, theta_ref)


@pytest.mark.parametrize("traces", ["accumulating", "replacing"])
@pytest.mark.parametrize("trace_decay", ["lambda", "gamma_lambda"])
def test_td_critic_equals_its_numpy_path(monkeypatch, loops, traces, trace_decay):
    S, R = walk(150)

    def run():
        c = TdCritic(GRIDS["pendulum 20x20"](), 0.2, traces=traces, trace_decay=trace_decay)
        deltas = []
        for k in range(150):
            deltas.append(c.observe(S[k], R[k], S[k + 1], terminal=k % 50 == 49))
            if k % 50 == 49:
                c.end_trial()
        return np.array(deltas), c.theta.copy(), c.trace.copy()

    out = []
    for enabled in (True, False):
        monkeypatch.setattr(kernels, "ENABLED", enabled)
        out.append(run())
    for g, r in zip(*out, strict=True):
        assert identical(g, r)


# -- the critics' dot products -------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 2, 7, 8, 9, 31, 100, 225, 400, 2401])
def test_dot_method_is_the_matmul_of_the_critics(n):
    # the critics call x.dot(θ) where the reference wrote x @ θ: the same BLAS ddot/dgemv
    for _ in range(20):
        x, theta = RNG.normal(size=n) * RNG.uniform(0, 1e3, size=n), RNG.normal(size=n)
        assert identical(x.dot(theta), x @ theta)
        assert identical(x[::2].dot(theta[::2]), x[::2] @ theta[::2])  # strided
        for d in (1, 2, 4):
            jac = RNG.normal(size=(n, d))
            assert identical(jac.T.dot(theta), jac.T @ theta)


# -- the critics' feature cache ---------------------------------------------------------------
def critics():
    f = GRIDS["pendulum 20x20"]()
    return {
        "lstd": LstdCritic(f, mode="per_step", cache_jacobian=True, cond_warn=None),
        "td": TdCritic(f, alpha=0.3, cache_jacobian=True),
        "lstd, no jacobian": LstdCritic(RbfGrid([-3, -20], [3, 20], [7, 5]), mode="batched"),
    }


def walk(steps: int) -> tuple[np.ndarray, np.ndarray]:
    S = np.cumsum(RNG.normal(0.0, [0.3, 3.0], size=(steps + 1, 2)), axis=0)
    return S, -np.sum(S[:-1] ** 2 * [1.0, 0.01], axis=1)


@pytest.mark.parametrize("name", ["lstd", "td", "lstd, no jacobian"])
def test_cached_queries_equal_fresh_evaluations(monkeypatch, name):
    S, R = walk(60)
    c = critics()[name]
    for k in range(60):
        c.observe(S[k], R[k], S[k + 1])  # s is the cached s' of the step before
        s = S[k + 1]
        fresh = c.features._phi_jac(s[None])
        assert identical(c.value(s), float(fresh[0][0] @ c.theta))
        assert identical(c.gradient(s), fresh[1][0].T @ c.theta)
        assert identical(c.value(list(s)), c.value(s))  # a list misses the shortcut, same V
        assert identical(c.gradient(s.copy()), c.gradient(s))  # equal numbers: a hit
        s32 = s.astype(np.float32)  # other numbers: evaluated at them
        fresh32 = c.features._phi_jac(s32.astype(np.float64)[None])[1][0]
        assert identical(c.gradient(s32), fresh32.T @ c.theta)
        assert identical(c.value(s[None]), [c.value(s)])  # a batch of one is a batch


def test_a_critic_from_a_file_without_the_cache_key_learns_on_identically():
    S, R = walk(80)
    c = critics()["lstd"]
    for k in range(40):
        c.observe(S[k], R[k], S[k + 1])
    old = pickle.loads(pickle.dumps(c))
    del old.__dict__["_memo_key"]  # a critic written before the key existed: empty cache
    old.__dict__["_memo_state"] = S[40].copy()
    for k in range(40, 80):
        deltas = [x.observe(S[k], R[k], S[k + 1]) for x in (c, old)]
        assert deltas[0] == deltas[1]
        assert identical(old.gradient(S[k + 1]), c.gradient(S[k + 1]))
    assert identical(old.theta, c.theta)


def test_the_cache_sees_a_changed_array_and_bad_input_is_still_refused():
    S, R = walk(3)
    c = critics()["td"]
    c.observe(S[0], R[0], S[1])
    s = S[1].copy()
    g = c.gradient(s)
    s[0] += 1e-9  # the caller changes its array in place: no longer the cached state
    assert not identical(c.gradient(s), g)
    assert identical(c.gradient(s), c.features._phi_jac(s[None])[1][0].T @ c.theta)
    with pytest.raises(ValueError, match="s_next: contains non-finite"):
        c.observe(S[1], 0.0, np.array([np.nan, 1.0]))  # s cached, s' still checked
    with pytest.raises(ValueError, match=r"s: expected shape \(2,\)"):
        c.observe(S[1][None], 0.0, S[2])  # a (1, d) array is not the cached state
    with pytest.raises(ValueError, match="s: contains non-finite"):
        c.gradient(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match=r"r: expected a finite scalar"):
        c.observe(S[1], math.inf, S[2])
    nan = np.full(2, np.nan)
    assert not c._cached(nan) and not critics()["td"]._cached(S[1])  # empty cache: no hit


# -- the acting glue ----------------------------------------------------------------------------
SPECIAL = [-0.0, 0.0, 1.0, -1.0, 2.5, -2.5, 1e-320, np.inf, -np.inf, np.nan]


def same_bits(got, ref) -> bool:
    """Equal as IEEE values, the sign of zero included (NaN equals NaN)."""
    got, ref = np.asarray(got), np.asarray(ref)
    both_nan = np.isnan(got) & np.isnan(ref)
    return got.shape == ref.shape and bool(
        np.all(both_nan | ((got == ref) & (np.signbit(got) == np.signbit(ref))))
    )


def test_clip_kernels_follow_numpy_maximum_and_minimum(loops):
    from itertools import product

    from lrsel.arrays import clip

    X, L, H = (np.array(v) for v in zip(*product(SPECIAL, SPECIAL, SPECIAL), strict=True))
    noise = RNG.choice(SPECIAL, size=X.size)
    c, P = 0.485, RNG.choice([0.1, 2.0, 1e-300, 7.0], size=X.size)
    with np.errstate(invalid="ignore", over="ignore"):  # inf - inf, on both sides
        got = noise.copy()
        kernels.clipped_noisy(got, X, L, H)
        assert same_bits(got, clip(X + noise, L, H))
        got = X.copy()
        kernels.clipped_first_order(got, c, P, L, H)
        assert same_bits(got, clip(c * X / P, L, H))


@pytest.mark.parametrize("m", [1, 2, 3])
def test_clipped_first_order_action_equals_the_numpy_path(monkeypatch, loops, m):
    from lrsel.agents.value_gradient import clipped_first_order_action

    for _ in range(50):
        dV, beta_a = RNG.normal(0, 30, size=4), RNG.normal(size=(4, m))
        P, low = RNG.uniform(0.01, 2, size=m), -RNG.uniform(0.5, 3, size=m)
        out = []
        for enabled in (True, False):
            monkeypatch.setattr(kernels, "ENABLED", enabled)
            out.append(clipped_first_order_action(dV, beta_a, P, 0.97, low, -low))
        assert same_bits(*out) and out[0].dtype == np.float64


@pytest.mark.parametrize("name", ["vgbp-td", "mlac"])
def test_acting_agents_learn_identically_with_and_without_kernels(monkeypatch, name):
    # vgbp-lstd on both tasks is compared in tests/test_kernels.py
    task = "pendulum-swingup"
    config = RunConfig(task, name, agent_class(name).resolve_params(load_spec(task)), trials=2)
    out = []
    for enabled in (True, False):
        monkeypatch.setattr(kernels, "ENABLED", enabled)
        out.append([r[:6] for r in repetition(config, 0).rows])
    assert out[0] == out[1]


# -- argument checks ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "x",
    [
        np.array([0.5, -2.0]),
        np.array([1e308, 1e308]),  # finite entries whose sum overflows
        np.array([0, 3]),
        np.array([0.5, -2.0], dtype=np.float32),
        np.arange(4.0)[::2],  # a strided view
        [0.5, -2.0],
    ],
)
def test_as_vector_accepts_what_it_accepted(x):
    v = as_vector(x, 2, "s")
    assert v.dtype == np.float64 and v.shape == (2,)
    assert np.array_equal(v, np.asarray(x, dtype=np.float64))
    if type(x) is np.ndarray and x.dtype == np.float64:
        assert v is x  # no copy


@pytest.mark.parametrize(
    "x, message",
    [
        (np.array([0.5, np.inf]), "s: contains non-finite"),
        (np.array([np.nan, 1.0]), "s: contains non-finite"),
        (np.array([1.0, 2.0, 3.0]), r"s: expected shape \(2,\), got shape \(3,\)"),
        (np.ones((1, 2)), r"s: expected shape \(2,\), got shape \(1, 2\)"),
        ("ab", "s: expected a float array"),
    ],
)
def test_as_vector_refuses_what_it_refused(x, message):
    with pytest.raises(ValueError, match=message):
        as_vector(x, 2, "s")


# -- whole agents -------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["vgbp-lstd", "vgbp-td", "sac"])
def test_an_agent_saved_before_the_new_attributes_learns_on_identically(name):
    task = "pendulum-swingup"
    config = RunConfig(task, name, agent_class(name).resolve_params(load_spec(task)), trials=2)
    agent = new_agent(config, 0)
    repetition(config, 0, agent=agent)
    old = pickle.loads(pickle.dumps(agent))
    for block in (getattr(old, "critic", None), getattr(old, "features", None)):
        if block is None:
            continue
        block.__dict__.pop("_memo_key", None)
        feats = getattr(block, "features", block)
        if isinstance(feats, RbfGrid):
            feats.__dict__.pop("_consts", None)
            feats.__dict__.pop("_work1", None)
    old = pickle.loads(pickle.dumps(old))
    rows = [np.array(repetition(config, 1, agent=a).rows)[:, [1, 2, 3]] for a in (agent, old)]
    np.testing.assert_array_equal(rows[0], rows[1])
