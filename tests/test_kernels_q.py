"""The fast paths of the value-based agents give the reference results bit for bit.

* ``kernels_q.trace_step`` (compiled, and as its plain Python loop) against the NumPy update
  ``e *= λ; e[a] += φ; θ += (α δ) e`` over random shapes, scales, decays 0 and 1, in place and
  into a second buffer;
* ``LinearActionValues`` with and without the kernel over random transition sequences
  (Sarsa and Q(λ) with trace cuts, terminal steps, trial ends);
* ``ndarray.dot`` (used for Q) against the ``@`` products the code used before;
* the lazily evaluated ``last_greedy_action`` against the greedy action computed eagerly by
  an independent loop, also when ``observe`` runs twice without an ``act`` between;
* whole learning curves with and without the kernel.
"""

from __future__ import annotations

import numpy as np
import pytest

from lrsel import kernels, kernels_q
from lrsel.agents import agent_class
from lrsel.critics.action_values import LinearActionValues
from lrsel.experiment import RunConfig, run_repetition
from lrsel.spec import load_spec

RNG = np.random.default_rng(1818)


@pytest.fixture
def loops(kernel_loops):
    """Run the kernel compiled (numba, when installed) or as the plain Python loops."""
    return kernel_loops(kernels_q)


def reference_step(theta, e, a, phi, decay, c):
    """The NumPy update of ``LinearActionValues`` as it was written before the kernel."""
    e *= decay
    e[a] += phi
    theta += c * e


@pytest.mark.parametrize("in_place", [True, False])
def test_trace_step_equals_the_numpy_update(loops, in_place):
    for _ in range(200):
        A, n = int(RNG.integers(1, 10)), int(RNG.integers(1, 500))
        scale = 10.0 ** RNG.integers(-6, 6)
        theta = RNG.normal(size=(A, n)) * scale
        e = RNG.normal(size=(A, n)) * RNG.choice([0.0, 1e-3, 1.0])
        phi = RNG.random(n)
        a = int(RNG.integers(A))
        decay = float(RNG.choice([0.0, 1.0, RNG.random()]))
        c = float(RNG.normal() * 10.0 ** RNG.integers(-8, 2))
        th_ref, e_ref = theta.copy(), e.copy()
        reference_step(th_ref, e_ref, a, phi, decay, c)
        out = theta if in_place else np.full_like(theta, np.nan)
        before = theta.copy()
        kernels_q.trace_step(out, theta, e, a, phi, decay, c)
        assert np.array_equal(out, th_ref) and np.array_equal(e, e_ref)
        if not in_place:
            assert np.array_equal(theta, before)  # the old weights are left untouched


def test_trace_step_propagates_non_finite_values_as_numpy(loops):
    theta, e, phi = np.zeros((3, 4)), np.zeros((3, 4)), np.ones(4)
    th_ref, e_ref = theta.copy(), e.copy()
    with np.errstate(invalid="ignore"):
        reference_step(th_ref, e_ref, 1, phi, 0.5, np.inf)  # 0 · inf = nan off row 1
    with np.errstate(invalid="ignore"):
        kernels_q.trace_step(theta, theta, e, 1, phi, 0.5, np.inf)
    assert np.array_equal(theta, th_ref, equal_nan=True) and np.isnan(theta[0]).all()


def drive(q: LinearActionValues, rule: str, steps: int, seed: int) -> list:
    """Random transitions through ``q``: every δ and θ, trace cuts, terminals, trial ends."""
    rng = np.random.default_rng(seed)
    out = []
    phi = rng.random(q.n_features)
    for k in range(steps):
        phi_next = rng.random(q.n_features)
        phi_next /= phi_next.sum()
        a, a_next = int(rng.integers(q.n_actions)), int(rng.integers(q.n_actions))
        terminal = bool(rng.random() < 0.05)
        r = float(rng.normal())
        if rule == "sarsa":
            out.append(q.sarsa(phi, a, r, phi_next, a_next, terminal))
        else:
            q_next = q.values(phi_next) if k % 2 else None  # given by the caller or not
            out.append(q.q_learning(phi, a, r, phi_next, a_next, terminal, q_next=q_next))
        out.append(q.theta.copy())
        out.append(q.trace.copy())
        if terminal or k % 37 == 36:
            q.end_trial()
        phi = phi_next
    return out


@pytest.mark.parametrize("rule, lam", [("sarsa", 0.85), ("q", 0.0), ("q", 0.9)])
@pytest.mark.parametrize("shape", [(3, 400), (9, 225), (1, 1)])
def test_action_values_identical_with_and_without_kernel(monkeypatch, loops, rule, lam, shape):
    results = []
    for enabled in (True, False):
        monkeypatch.setattr(kernels, "ENABLED", enabled)
        q = LinearActionValues(shape[1], shape[0], 0.5, 0.97, lam)
        results.append(drive(q, rule, 150, seed=3))
    for got, ref in zip(*results, strict=True):
        assert np.array_equal(got, ref)


def reference_q_learning(q, phi, a, r, phi_next, a_next, terminal, q_next):
    """Watkins' step as ``LinearActionValues.q_learning`` was written before (NumPy max)."""
    best = float(q_next.max())
    target = r if terminal else r + q.gamma * best
    delta = target - float(q.theta[a] @ phi)
    q.trace *= q._decay
    q.trace[a] += phi
    q.theta += (q.alpha * delta) * q.trace
    if a_next is not None and q_next[a_next] < best:
        q.trace[:] = 0.0
    return delta


@pytest.mark.parametrize("lam", [0.0, 0.7])
def test_q_learning_equals_the_previous_code_with_ties_and_non_finite_values(lam):
    specials = [np.nan, np.inf, -np.inf, 0.0, -0.0, 1.0]
    with np.errstate(invalid="ignore", over="ignore"):
        for k in range(300):
            A, n = int(RNG.choice([2, 3, 9])), int(RNG.choice([5, 50]))
            fast = LinearActionValues(n, A, 0.5, 0.97, lam)
            fast.theta[:] = RNG.normal(size=(A, n))
            fast.trace[:] = RNG.random((A, n))
            ref = LinearActionValues(n, A, 0.5, 0.97, lam)
            ref.theta[:], ref.trace[:] = fast.theta, fast.trace
            q_next = RNG.normal(size=A)
            if k % 3 == 0:  # ties and special values at random places
                q_next[RNG.integers(A, size=2)] = RNG.choice(specials, size=2)
            if k % 3 == 1:
                q_next[:] = RNG.choice([0.0, 1.0])
            phi, phi2 = RNG.random(n), RNG.random(n)
            a, a_next = int(RNG.integers(A)), int(RNG.integers(A))
            args = (phi, a, float(RNG.normal()), phi2, a_next, bool(k % 5 == 0))
            d_ref = reference_q_learning(ref, *args, q_next)
            d = fast.q_learning(*args, q_next=q_next)
            assert np.array_equal(d, d_ref, equal_nan=True)
            assert np.array_equal(fast.theta, ref.theta, equal_nan=True)
            assert np.array_equal(fast.trace, ref.trace, equal_nan=True)


def test_dot_products_equal_the_matmul_forms():
    # Q(s, ·) = θ φ by ndarray.dot and the row dot products: the same BLAS calls as the
    # φ @ θᵀ and θ_a @ φ the code used before, so identical bit for bit
    for _ in range(2000):
        A, n = int(RNG.choice([1, 3, 9])), int(RNG.choice([1, 17, 225, 400]))
        theta = RNG.normal(size=(A, n)) * 10.0 ** RNG.integers(-4, 4)
        phi = RNG.random(n)
        phi /= phi.sum()
        q = LinearActionValues(n, A, 0.5, 0.9, 0.0)
        q.theta[:] = theta
        assert np.array_equal(q.values(phi), phi @ theta.T)
        a = int(RNG.integers(A))
        assert theta[a].dot(phi) == theta[a] @ phi
    batch = RNG.random((5, n))
    assert np.array_equal(q.values(batch), batch @ theta.T)


def test_update_leaves_the_previous_weights_unchanged_until_the_next():
    q = LinearActionValues(4, 2, 0.5, 0.9, 0.5)
    phi = np.array([0.1, 0.2, 0.3, 0.4])
    held = q.theta
    q.sarsa(phi, 0, -1.0, phi, 1)
    assert (held == 0.0).all() and q.theta is not held and q.theta[0].sum() < 0
    first = q.theta.copy()
    q.sarsa(phi, 1, -1.0, phi, 0)  # writes into ``held``
    assert q.theta is held and not np.array_equal(q.theta, first)


def eager_greedy(agent, s):
    """The greedy action at s under the agent's current θ, computed independently."""
    q = agent.features(s) @ agent.q.theta.T
    return agent.actions[np.flatnonzero(q == q.max())[0]]


@pytest.mark.parametrize("task", ["pendulum-swingup", "arm-regulator"])
@pytest.mark.parametrize("name", ["sarsa", "q-learning"])
def test_last_greedy_action_is_the_greedy_action_when_act_ran(task, name):
    spec = load_spec(task)
    agent = agent_class(name).build(spec, {}, rng=4)
    rng = np.random.default_rng(5)
    low, high = np.asarray(agent.features.grid.low), np.asarray(agent.features.grid.high)
    s = rng.uniform(low, high)
    agent.begin_trial(s)
    # distinct greedy actions, close enough that one update can change them
    agent.q.theta[:] = 1e-3 * rng.normal(size=agent.q.theta.shape)
    for k in range(60):
        a = agent.act(s)
        expected = eager_greedy(agent, s)
        s2 = rng.uniform(low, high)
        agent.observe(s, a, float(rng.normal()), s2, False)
        if k % 3 == 1:  # an extra transition not chosen by act: θ changes twice
            agent.observe(s2, agent.actions[0], float(rng.normal()), s2.copy(), False)
        if k % 2 == 0:  # read after the update(s), as the runner does
            assert np.array_equal(agent.last_greedy_action, expected)
        s = s2


def test_learning_curves_identical_with_and_without_kernel(monkeypatch):
    spec = load_spec("pendulum-swingup")
    for name in ("sarsa", "q-learning"):
        params = agent_class(name).resolve_params(spec)
        config = RunConfig("pendulum-swingup", name, params, trials=3, seed=3)
        rows = []
        for enabled in (True, False):
            monkeypatch.setattr(kernels, "ENABLED", enabled)
            rows.append([r[:6] for r in run_repetition(config, 0)])
        assert rows[0] == rows[1]


def test_the_kernel_is_used_by_the_update(monkeypatch):
    class Called(Exception):
        pass

    def stub(*args):
        raise Called

    monkeypatch.setattr(kernels, "ENABLED", True)
    monkeypatch.setattr(kernels_q, "trace_step", stub)
    with pytest.raises(Called):
        LinearActionValues(3, 2, 0.5, 0.9, 0.5).sarsa(np.ones(3), 0, 1.0, np.ones(3), 1)
