"""Learning-parameter-free options: q=auto (F3) and model_k / model_scaling = auto (F4)."""

import learning
import numpy as np
import pytest

from lrsel.agents import agent_class
from lrsel.agents.params import ParamError
from lrsel.critics import LstdCritic
from lrsel.critics.overfit import AutoPrior, feasible_value_range
from lrsel.features import RbfGrid
from lrsel.llr import LocalLinearModel
from lrsel.process_model import K_CANDIDATES, ModelSelection, ProcessModel
from lrsel.spec import load_spec

PEND = "pendulum-swingup"


def test_q_auto_is_accepted_and_the_default_stays_the_tuned_q():
    spec = load_spec(PEND)
    cls = agent_class("vgbp-lstd")
    assert cls.resolve_params(spec)["q"] == 0.5
    agent = cls.build(spec, {}, 0)
    assert agent.auto_q is None and agent.critic.system.q == 0.5
    agent = cls.build(spec, {"q": "auto"}, 0)
    assert agent.auto_q is not None and agent.critic.system.q == 1e-3
    with pytest.raises(ParamError, match="or auto"):
        cls.resolve_params(spec, {"q": "automatic"})
    with pytest.raises(ParamError):  # other numbers do not take "auto"
        cls.resolve_params(spec, {"lam": "auto"})


def test_feasible_range_of_the_pendulum():
    """r_min = −(5π² + 0.1·25² + 3²) = −120.8, V_min = r_min/(1 − 0.97) (F3)."""
    spec = load_spec(PEND)
    lo, hi = feasible_value_range(spec, np.array([-np.pi, -25.0]), np.array([np.pi, 25.0]))
    assert lo == pytest.approx(-(5 * np.pi**2 + 62.5 + 9.0) / 0.03) and hi == 0.0


def test_lowest_return_is_the_rescaled_truncated_return():
    rng = np.random.default_rng(0)
    r = -rng.uniform(0, 100, 40)
    guard = AutoPrior(gamma=0.9, task_range=(-1e6, 0.0))
    for x in r:
        guard.observe_reward(x)
    guard._end_trial_returns()
    expected = 0.0
    for k in range(20):  # first half of the trial
        G = sum(0.9 ** (j - k) * r[j] for j in range(k, 40))
        expected = min(expected, G / (1 - 0.9 ** (40 - k)))
    assert guard.lowest_return == pytest.approx(expected)
    # a constant reward c gives c/(1 − γ), the value of receiving it forever
    guard = AutoPrior(gamma=0.9, task_range=(-1e6, 0.0))
    for _ in range(30):
        guard.observe_reward(-2.0)
    guard._end_trial_returns()
    assert guard.lowest_return == pytest.approx(-20.0)


class FakeCritic:
    def __init__(self, theta, cond=1.0):
        self.theta, self.cond = np.asarray(theta, float), cond


def test_overfit_flags_weights_outside_the_range_and_nothing_inside():
    guard = AutoPrior(gamma=0.9, task_range=(-100.0, 0.0), bounds="task", margin=0.01)
    assert guard.overfit(FakeCritic([-99.0, 0.0, -50.0])) == ""
    assert "V_min" in guard.overfit(FakeCritic([-102.0, 0.0]))
    assert "V_max" in guard.overfit(FakeCritic([-10.0, 1.5]))
    assert guard.overfit(FakeCritic([-10.0, 0.9])) == ""  # within the 1 % pad
    guard.cond_max = 1e3
    assert "cond" in guard.overfit(FakeCritic([-10.0], cond=1e4))


def lstd_with(q, transitions):
    critic = LstdCritic(RbfGrid([-1, -1], [1, 1], [4, 4]), gamma=0.9, lam=0.3, q=q,
                        mode="batched")  # fmt: skip
    for s, r, s2 in transitions:
        critic.observe(s, r, s2, False)
    critic.end_trial()
    return critic


def test_restart_keeping_the_data_equals_lstd_started_with_the_larger_prior():
    rng = np.random.default_rng(1)
    S = rng.uniform(-1, 1, (60, 2))
    data = [(S[i], -float(S[i] @ S[i]), S[i + 1]) for i in range(59)]
    small = lstd_with(1e-3, data)
    guard = AutoPrior(gamma=0.9, task_range=(-1e-9, 0.0), bounds="task", q=1e-3)
    assert guard.check(small) and guard.q == pytest.approx(1e-2)
    np.testing.assert_allclose(small.theta, lstd_with(1e-2, data).theta, rtol=1e-9, atol=1e-12)
    guard.restart = "reset"
    assert guard.check(small) and small.system.q == pytest.approx(0.1)
    np.testing.assert_array_equal(small.theta, 0.0)  # b₀ = 0: θ₀ = b₀/q


def test_restarts_stop_at_q_max():
    guard = AutoPrior(gamma=0.9, task_range=(-1.0, 0.0), bounds="task", q=100.0, q_max=1e3)
    critic = lstd_with(100.0, [(np.zeros(2), -50.0, np.zeros(2))] * 200)
    assert guard.check(critic) and not guard.check(critic) and guard.q == 1e3


@pytest.mark.slow
def test_q_auto_from_an_overfitting_start_detects_it_and_learns_the_swing_up():
    """Section 7-1-1: q=auto starts from the overfitting A₀ = 10⁻³I, must detect it and
    learn the swing-up (the check: tests/learning.py, q_auto_swing_up)."""
    learning.assert_one_repetition_passes("q-auto-swing-up")


def llr_memory(X, Y, k, scaling):
    llr = LocalLinearModel(X.shape[1], Y.shape[1], len(X) + 10, k, scaling=scaling,
                           replacement="oldest")  # fmt: skip
    for x, y in zip(X, Y, strict=True):
        llr.add(x, y)
    return llr


def test_candidate_predictions_match_the_llr_fit():
    """The selector's prediction for each (K, W) is the LLR's own prediction with that K, W."""
    rng = np.random.default_rng(2)
    X = rng.uniform(-1, 1, (300, 3))
    Y = np.stack([np.sin(3 * X[:, 0]) + X[:, 1] ** 2, X[:, 2] * X[:, 0]], axis=1)
    llr = llr_memory(X, Y, 30, [1.0, 0.5, 2.0])
    sel = ModelSelection(llr, auto_k=True, auto_scaling=True, every=10**9)
    sel._y_m2[:] = 1.0
    sel.seen = 2  # unit output variances: errors are plain squared errors
    x = np.array([0.1, -0.2, 0.3])
    y = np.array([0.5, 0.0])
    e = sel.errors(x, y)
    for i, w in enumerate(sel.scalings):
        for j, k in enumerate(K_CANDIDATES):
            ref = llr_memory(X, Y, k, w).query(x).y
            assert e[i, j] == pytest.approx(((y - ref) ** 2).sum(), rel=1e-6, abs=1e-10)


def stream(rng, n, f, noise, spread):
    X = rng.uniform(-1, 1, (n, 2)) * spread
    return X, f(X)[:, None] + noise * rng.standard_normal((n, 1))


def test_k_auto_picks_many_neighbours_for_noisy_linear_data_and_few_for_curved_data():
    rng = np.random.default_rng(3)
    picks = {}

    def curved(X):
        return np.sin(4 * X[:, 0]) * np.cos(4 * X[:, 1])

    for name, f, noise in (("noisy-linear", lambda X: X[:, 0] + X[:, 1], 0.3),
                           ("curved", curved, 0.0)):  # fmt: skip
        llr = LocalLinearModel(2, 1, 3000, 30, replacement="oldest")
        sel = ModelSelection(llr, auto_k=True, auto_scaling=False, every=200)
        X, Y = stream(rng, 2000, f, noise, 1.0)
        for x, y in zip(X, Y, strict=True):
            sel.observe(x, y)
            llr.add(x, y)
        picks[name] = llr.k
    assert picks["noisy-linear"] >= 50 and picks["curved"] <= 20


def test_scaling_auto_shrinks_the_weight_of_an_irrelevant_input():
    """y depends on x₀ only; x₁ spans 10× the range: W₁/W₀ must fall, and the selected model
    must predict better than the starting W."""
    rng = np.random.default_rng(4)

    def f(X):
        return np.sin(3 * X[:, 0])

    llr = LocalLinearModel(2, 1, 3000, 20, scaling=[1.0, 1.0], replacement="oldest")
    sel = ModelSelection(llr, auto_k=False, auto_scaling=True, every=100)
    X = rng.uniform(-1, 1, (1500, 2)) * [1.0, 10.0]
    for x, y in zip(X, f(X)[:, None], strict=True):
        sel.observe(x, y)
        llr.add(x, y)
    w = llr.memory.scaling
    assert w[1] / w[0] < 1 / 9  # at least two steps of 3
    test = rng.uniform(-1, 1, (200, 2)) * [1.0, 10.0]
    fixed = llr_memory(X, f(X)[:, None], 20, [1.0, 1.0])
    err_auto = np.mean((llr.predict(test)[:, 0] - f(test)) ** 2)
    err_fixed = np.mean((fixed.predict(test)[:, 0] - f(test)) ** 2)
    assert err_auto < 0.5 * err_fixed


def test_process_model_without_auto_is_unchanged_and_with_auto_selects():
    spec = load_spec(PEND)
    cls = agent_class("vgbp-lstd")
    p = cls.resolve_params(spec, {"model_k": "auto", "model_scaling": "auto"})
    assert p["model_k_start"] == 30 and p["model_scaling_start"] == [1.0, 0.1, 1.0]
    agent = cls.build(spec, {"model_k": "auto"}, 0)
    assert agent.model.selection is not None and agent.model.selection.every == 100
    assert cls.build(spec, {}, 0).model.selection is None
    pm = ProcessModel(2, 1, 50, 5, [1.0, 1.0, 1.0], [True, False], auto=("k",), select_every=5)
    rng = np.random.default_rng(0)
    for _ in range(40):
        s, a = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 1)
        pm.add(s, a, s + 0.1 * a[0])
    assert pm.selection.history and pm.llr.k in K_CANDIDATES
