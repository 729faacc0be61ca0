"""The actor-critic fast paths (lrsel.kernels_ac and the per-step shortcuts of the
actor-critic blocks) give the reference results bit for bit.

Each kernel is compared with its NumPy reference (``<name>_reference``, the code it
replaced) on random inputs, compiled and as plain Python loops; each block with
``kernels.ENABLED`` on and off; and the shortcuts that are not kernels (‖·‖ as √(u·u), the
angle test's remembered norm, φ(s) reused from the critic's cache) against the formulas
they replace. ``np.array_equal``: the fast paths perform the same IEEE operations in the
same order, so anything short of identity is a bug.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lrsel import kernels, kernels_ac
from lrsel.actors import AngleTest, FisherEstimate, angle_deg, norm
from lrsel.agents import agent_class
from lrsel.critics import LstdQCritic, TdQCritic
from lrsel.experiment import RunConfig, new_agent, run_repetition
from lrsel.features import RbfGrid
from lrsel.policies import GaussianPolicy
from lrsel.spec import load_spec

RNG = np.random.default_rng(1818)
KERNELS = [n for n in kernels_ac.__all__ if not n.endswith("_reference")]
AC_CASES = [
    ("sac", {}),
    ("sac", {"critic": "lstd"}),
    ("vac-lstd", {}),
    ("nac-lstd", {}),
    ("vac-td", {}),
    ("nac-td", {}),
]


@pytest.fixture
def loops(kernel_loops):
    """Run the kernels compiled (numba, when installed) or as the plain Python loops."""
    return kernel_loops(kernels_ac)


def identical(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=True))


def scaled(shape) -> np.ndarray:
    """Random values over many orders of magnitude (rounding differences show up)."""
    return RNG.standard_normal(shape) * 10.0 ** RNG.integers(-6, 6, shape)


# -- kernels against their references -------------------------------------------------------
@pytest.mark.parametrize("shape", [(1, 1), (1, 100), (2, 81), (100, 100), (7, 3)])
def test_add_outer_matches_reference(loops, shape):
    M = scaled(shape)
    for _ in range(5):
        x, y = scaled(shape[0]), scaled(shape[1])
        got, ref = M.copy(), M.copy()
        kernels_ac.add_outer(got, x, y)
        kernels_ac.add_outer_reference(ref, x, y, np.empty(shape))
        assert identical(got, ref)
        assert identical(ref, M + np.outer(x, y))  # the reference is what it replaced
        M = ref


@pytest.mark.parametrize("n", [1, 5, 200])
def test_td_trace_step_matches_reference(loops, n):
    trace, params = scaled(n), scaled(n)
    t_ref, p_ref = trace.copy(), params.copy()
    for decay in (0.0, 0.85, 1.0):
        hat, step = scaled(n), float(scaled(1)[0])
        kernels_ac.td_trace_step(trace, params, hat, decay, step)
        kernels_ac.td_trace_step_reference(t_ref, p_ref, hat, decay, step)
        assert identical(trace, t_ref) and identical(params, p_ref)


@pytest.mark.parametrize("nc, nw", [(1, 1), (100, 100), (81, 162)])
@pytest.mark.parametrize("psi_scale", [1.0, math.sqrt(1e-3 / 100.0)])
@pytest.mark.parametrize("has_next", [True, False])
def test_lstdq_vectors_match_reference(loops, nc, nw, psi_scale, has_next):
    n = nc + nw
    got = [np.full(n, np.nan), scaled(n), np.full(n, np.nan)]  # hat, e, u
    ref = [v.copy() for v in got]
    for decay in (0.6, 0.0, 1.0):
        phi, psi, phi_next = scaled(nc), scaled(nw), scaled(nc)
        args = (phi, psi, psi_scale, phi_next, 0.97, decay, has_next)
        kernels_ac.lstdq_vectors(*got, *args)
        kernels_ac.lstdq_vectors_reference(*ref, *args)
        for g, r in zip(got, ref, strict=True):
            assert identical(g, r)


@pytest.mark.parametrize("cap, m", [(1, 1), (32, 1), (32, 17), (32, 32), (5, 3)])
def test_abs_colsum_max_matches_reference(loops, cap, m):
    for _ in range(20):
        C = scaled((cap, cap))[:m, :m]  # the capacitance matrix is a corner of a buffer
        assert kernels_ac.abs_colsum_max(C) == kernels_ac.abs_colsum_max_reference(C)
    C = scaled((cap, cap))[:m, :m]
    C[m // 2, m - 1] = np.nan
    assert math.isnan(kernels_ac.abs_colsum_max(C))
    assert math.isnan(kernels_ac.abs_colsum_max_reference(C))


@pytest.mark.parametrize("n", [1, 3, 200])
def test_discount_prior_matches_reference(loops, n):
    for eta in (0.99, 0.95, 0.0, 1.0):
        A = scaled((n, n))
        got, ref = A.copy(), A.copy()
        add = (1.0 - eta) * 1e-3
        kernels_ac.discount_prior(got, eta, add)
        kernels_ac.discount_prior_reference(ref, eta, add, True)
        assert identical(got, ref)
        expected = A * eta  # the reference is what it replaced
        expected[np.diag_indices(n)] += add
        assert identical(ref, expected)


# -- blocks with the kernels on and off -----------------------------------------------------
def both_paths(monkeypatch, run):
    out = []
    for enabled in (True, False):
        monkeypatch.setattr(kernels, "ENABLED", enabled)
        out.append(run())
    return out


def test_fisher_sum_matches_reference(monkeypatch, loops):
    phis, ws = np.abs(scaled((300, 30))), scaled((300, 60))

    def run():
        f = FisherEstimate(30, [0.5, 2.0], 0.9)
        out = []
        for k, phi in enumerate(phis):
            f.add(phi)
            if k % 7 == 3:
                f.forget()
                out.append(f.vanilla(ws[k]))
        return out + [f.S, f.N]

    got, ref = both_paths(monkeypatch, run)
    assert all(identical(g, r) for g, r in zip(got, ref, strict=True))
    S = np.zeros((30, 30))  # and the sum is Σ φφᵀ, as np.outer adds it
    for k, phi in enumerate(phis):
        S += np.outer(phi, phi)
        if k % 7 == 3:
            S *= 0.9
    assert identical(ref[-2], S)


@pytest.mark.parametrize("m", [1, 2, 3])
def test_vanilla_gradient_matches_the_broadcast_formula(m):
    for _ in range(30):
        f = FisherEstimate(40, np.abs(scaled(m)) + 1e-3, 0.9)
        for _ in range(int(RNG.integers(1, 30))):
            f.add(np.abs(scaled(40)))
            if RNG.random() < 0.3:
                f.forget()
        w = scaled(m * 40)
        expected = ((w.reshape(m, 40) @ f.S) * (f.inv_var[:, None] / f.N)).reshape(-1)
        assert identical(f.vanilla(w), expected)  # the formula it replaced


def test_policy_add_outer_matches_numpy(monkeypatch, loops):
    grid = RbfGrid([-1.0, -2.0], [1.0, 2.0], [4, 5])

    cs, phis = scaled((20, 2)), np.abs(scaled((20, 20)))

    def run():
        pi = GaussianPolicy(grid, 2, [0.1, 0.3], theta0=0.5)
        for c, phi in zip(cs, phis, strict=True):
            pi.add_outer(c, phi)
        return pi.params.copy()

    got, ref = both_paths(monkeypatch, run)
    assert identical(got, ref)
    pi = GaussianPolicy(grid, 2, [0.1, 0.3], theta0=0.5)
    c, phi = scaled(2), np.abs(scaled(20))
    expected = pi.weights + np.outer(c, phi)
    pi.add_outer(c, phi)
    assert identical(pi.weights, expected)


def transitions(dim, steps, terminal_every=37):
    S = RNG.uniform(-3.0, 3.0, (steps + 1, dim))
    R = -10.0 * np.abs(RNG.standard_normal(steps))
    T = [(k + 1) % terminal_every == 0 for k in range(steps)]
    return S, R, T


@pytest.mark.parametrize("make", ["lstdq", "lstdq-qw", "tdq"])
def test_q_critics_match_reference(monkeypatch, loops, make):
    grid = RbfGrid([-3.0, -3.0], [3.0, 3.0], [5, 4])
    S, R, T = transitions(2, 240)
    psis = RNG.standard_normal((240, 40)) * 3.0

    def run():
        if make == "tdq":
            critic = TdQCritic(grid, 40, alpha=0.01, lam=0.85)
        else:
            q_w = 10.0 if make == "lstdq-qw" else None
            critic = LstdQCritic(grid, 40, q=1e-3, q_w=q_w, mode="factored", cond_warn=None)
        out = []
        for k in range(240):
            s = S[k] if k == 0 or T[k - 1] else S[k]  # a new trial starts off the cache
            out.append(critic.observe(s, R[k], S[k + 1], T[k], psi=psis[k]))
            out.append(critic.w.copy())
            if T[k]:
                critic.end_trial()
            if k % 11 == 5:
                critic.forget(0.9)
        return out + [critic.theta, critic.trace]

    got, ref = both_paths(monkeypatch, run)
    assert np.isfinite(ref[-2]).all()  # a critic that stayed finite: the comparison means something
    assert all(identical(g, r) for g, r in zip(got, ref, strict=True))


# -- shortcuts that are not kernels ---------------------------------------------------------
def test_norm_is_numpys_norm_bit_for_bit():
    for _ in range(3000):
        n = int(RNG.integers(1, 500))
        u = scaled(n)
        base = np.empty(n + 8)  # and at every alignment of the data
        v = base[(off := int(RNG.integers(0, 8))) : off + n]
        v[:] = u
        assert norm(u) == norm(v) == float(np.linalg.norm(u))
    assert norm(np.zeros(3)) == 0.0
    assert math.isnan(norm(np.array([1.0, np.nan])))


def reference_angle(u, v) -> float:
    """angle_deg as it was: both norms by np.linalg.norm."""
    nu, nv = float(np.linalg.norm(u)), float(np.linalg.norm(v))
    if not (nu > 0.0 and nv > 0.0 and math.isfinite(nu) and math.isfinite(nv)):
        return math.inf
    c = float(u @ v) / (nu * nv)
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


def test_angle_test_with_remembered_norm_matches_reference():
    test, previous = AngleTest(1.0, 50), np.zeros(50)
    w = scaled(50)
    for k in range(2000):
        # mostly small changes (the test passes), some jumps, zeros, NaN and restarts
        kind = k % 17
        if kind == 0:
            w = scaled(50)
        elif kind == 5:
            w = np.zeros(50)
        elif kind == 9:
            w = np.full(50, np.nan)
        else:
            w = (w if np.isfinite(w).all() and w.any() else scaled(50)) * (
                1.0 + 1e-3 * RNG.standard_normal(50)
            )
        expected = reference_angle(w, previous)
        passed = test.passed(w)
        assert test.last_angle == expected or (math.isnan(expected) and math.isnan(test.last_angle))
        assert passed == (expected <= 1.0)
        previous = w.copy()
        if kind == 13:
            w = scaled(50)
            test.restart(w)
            previous = w.copy()
        assert angle_deg(w, previous) == reference_angle(w, previous)


def test_score_and_parameter_step_match_the_numpy_formulas():
    grid = RbfGrid([-1.0, -2.0], [1.0, 2.0], [4, 5])
    for m in (1, 2):
        pi = GaussianPolicy(grid, m, [0.1, 0.3][:m], theta0=0.2)
        for _ in range(50):
            phi, a, mu = np.abs(scaled(20)), scaled(m), scaled(m)
            expected = np.outer((a - mu) * pi.inv_var, phi).reshape(-1)
            assert identical(pi.score_from(phi, a, mu), expected)
            delta = scaled(20 * m)
            expected = pi.params + delta
            pi.add_to_params(delta)
            assert identical(pi.params, expected)
        with pytest.raises(ValueError, match="params: contains non-finite"):
            pi.add_to_params(np.full(20 * m, np.nan))  # as the params setter refuses it


def test_same_state_is_elementwise_equality():
    from lrsel.arrays import same_state

    a = np.array([0.5, -0.0])
    assert same_state(a, np.array([0.5, 0.0]))  # -0.0 == 0.0, as (a == b).all()
    assert not same_state(a, np.array([0.5, 1e-300]))
    assert not same_state(np.full(2, np.nan), np.full(2, np.nan))  # the empty cache
    nan = np.array([np.nan])
    assert not same_state(nan, nan)  # even the same array object
    assert not same_state(a, np.array([0.5, 0.0, 0.0]))


def test_tdq_forget_by_one_changes_nothing():
    grid = RbfGrid([-1.0], [1.0], [5])
    critic = TdQCritic(grid, 5, alpha=0.1)
    critic.observe(np.array([0.2]), -1.0, np.array([0.3]), psi=scaled(5))
    params, trace = critic.params.copy(), critic.trace.copy()
    critic.forget(1.0)
    assert identical(critic.params, params) and identical(critic.trace, trace)
    nc = critic.n_features
    params[nc:] *= 1.0  # what the multiplication gave
    trace[nc:] *= 1.0
    assert identical(critic.params, params) and identical(critic.trace, trace)


@pytest.mark.parametrize("agent, overrides", AC_CASES)
def test_act_reuses_the_critics_phi_of_s_next(agent, overrides):
    # after observe(s, a, r, s'), act(s') takes φ(s') from the critic's cache: the same
    # array values as a fresh evaluation, and the same action as without the cache
    spec = load_spec("pendulum-swingup")
    params = agent_class(agent).resolve_params(spec, overrides)
    config = RunConfig("pendulum-swingup", agent, params, trials=1, seed=4)
    ag = new_agent(config, 0)
    s = np.array([math.pi, 0.0])
    ag.begin_trial(s)
    for _ in range(30):
        a = ag.act(s)
        s_next = s + RNG.uniform(-0.3, 0.3, 2)
        ag.observe(s, a, -1.0, s_next, False)
        assert ag._phi_of(s_next) is ag.critic._memo_phi
        assert identical(ag._phi_of(s_next), ag.features._phi(s_next.reshape(1, -1))[0])
        s = s_next


@pytest.mark.parametrize("task", ["pendulum-swingup", "arm-regulator"])
@pytest.mark.parametrize("agent, overrides", AC_CASES)
def test_learning_curves_identical_with_and_without_kernels(monkeypatch, task, agent, overrides):
    params = agent_class(agent).resolve_params(load_spec(task), overrides)
    config = RunConfig(task, agent, params, trials=2, seed=5)
    got, ref = both_paths(monkeypatch, lambda: run_repetition(config, 0))
    assert [r[:6] + r[7:] for r in got] == [r[:6] + r[7:] for r in ref]  # all but wall_s


@pytest.mark.parametrize("name", KERNELS)
def test_every_kernel_is_used_by_its_block(kernel_used_by, name):
    agent = {
        "add_outer": "sac",
        "td_trace_step": "vac-td",
        "lstdq_vectors": "vac-lstd",
        "abs_colsum_max": "vac-lstd",
        "discount_prior": "vac-lstd",
    }[name]
    kernel_used_by(kernels_ac, name, agent)
