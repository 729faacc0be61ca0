"""VGBP: the action forms against discounted LQR, learning, greedy mode and persistence."""

import numpy as np
import pytest
from scipy.linalg import expm, solve_discrete_are

from lrsel.agents import agent_class
from lrsel.agents.value_gradient import first_order_action, next_state_action
from lrsel.experiment import RunConfig, run_repetition
from lrsel.rewards import QuadraticReward
from lrsel.spec import load_spec

# Table 4-1, linearised about the upright: ds/dt = A s + B u.
J, M, G, L, B_VISC, K, R = 1.91e-4, 5.50e-2, 9.81, 4.20e-2, 3.0e-6, 5.36e-2, 9.50
A_CT = np.array([[0.0, 1.0], [M * G * L / J, -(B_VISC + K**2 / R) / J]])
B_CT = np.array([[0.0], [K / (R * J)]])


def zoh(dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation via the augmented matrix exponential."""
    aug = np.zeros((3, 3))
    aug[:2, :2], aug[:2, 2:] = A_CT, B_CT
    E = expm(aug * dt)
    return E[:2, :2], E[:2, 2:]


class QuadraticValue:
    """V(s) = −sᵀ S s, the exact value of the discounted LQR problem (one state or a batch)."""

    def __init__(self, S):
        self.S = S

    def value(self, s):
        return -np.einsum("...i,ij,...j->...", s, self.S, s)

    def gradient(self, s):
        return -2.0 * s @ self.S


def lqr(dt: float, gamma: float, Q: np.ndarray, P: np.ndarray):
    """Discounted LQR with reward −s'ᵀQs' − aᵀPa on the next state.

    W = Q + γS is the DARE solution of (√γ A, B, Q, P); S = (W − Q)/γ; a* = −(P + BᵀWB)⁻¹BᵀWA s.
    """
    A, B = zoh(dt)
    W = solve_discrete_are(np.sqrt(gamma) * A, B, Q, P)
    S = (W - Q) / gamma
    gain = np.linalg.solve(P + B.T @ W @ B, B.T @ W @ A)
    return A, B, S, gain


def reward(Q, P):
    return QuadraticReward(np.diag(Q), np.diag(P), np.array([False, False]))


@pytest.mark.parametrize("s", [np.array([0.1, 0.0]), np.array([-0.05, 0.7])])
def test_next_state_form_gives_the_discounted_lqr_action(s):
    dt, gamma = 0.03, 0.97
    Q, P = np.diag([5.0, 0.1]), np.diag([1.0])
    A, B, S, gain = lqr(dt, gamma, Q, P)
    big = np.array([1e6])
    a = next_state_action(
        s, A, B, np.zeros(2), QuadraticValue(S), reward(Q, P), gamma, -big, big, start=np.zeros(1)
    )
    assert a == pytest.approx(-gain @ s, rel=1e-6)


def test_one_action_newton_step_is_numpys_1x1_solve_bit_for_bit():
    """next_state_action divides by the 1×1 Hessian where it called np.linalg.solve: LAPACK's
    LU solve of a 1×1 system is that division (not a multiplication by 1/H, which differs
    in the last bit for about a quarter of these), over 30 decades of magnitudes."""
    rng = np.random.default_rng(4)
    H = -np.exp(rng.uniform(-35.0, 35.0, 20000))
    g = rng.standard_normal(20000) * np.exp(rng.uniform(-35.0, 35.0, 20000))
    solved = np.array(
        [np.linalg.solve(h.reshape(1, 1), gi.reshape(1))[0] for h, gi in zip(H, g, strict=True)]
    )
    assert np.array_equal(solved, g / H)
    assert not np.array_equal(solved, g * (1.0 / H))  # the test can tell the two apart


def plain_next_state_action(s, beta_s, beta_a, beta_b, critic, reward, gamma, low, high, start):
    """The search of ``next_state_action`` written out plainly: the critic's checked
    queries, every Newton candidate evaluated; returns (action, objective evaluations)."""
    base = beta_s @ s + beta_b
    evaluations = 0

    def objective(A):
        nonlocal evaluations
        evaluations += 1
        X = base + A @ beta_a.T
        Xw = reward.wrap(X)
        return -(Xw * Xw) @ reward.Q - (A * A) @ reward.P + gamma * np.asarray(critic.value(X))

    def gradient(A):
        X = base + A @ beta_a.T
        dv = critic.gradient(X)
        return (-2.0 * reward.Q * reward.wrap(X) + gamma * dv) @ beta_a - 2.0 * reward.P * A

    axes = [np.linspace(lo, hi, 5) for lo, hi in zip(low, high, strict=True)]
    cands = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, len(low))
    cands = np.vstack([np.clip(start, low, high), cands])
    h = 1e-6 * (high - low)
    probe = np.vstack([np.zeros(len(low)), np.diag(h)])
    q = objective(cands)
    a, f = cands[int(np.argmax(q))].copy(), q[int(np.argmax(q))]
    for _ in range(4):
        dq = gradient(a + probe)
        H = (dq[1:] - dq[0]) / h[:, None]
        H = 0.5 * (H + H.T)
        concave = np.all(np.linalg.eigvalsh(H) < 0)
        step = -np.linalg.solve(H, dq[0]) if concave else dq[0] * 0.0
        a_new = np.clip(a + step, low, high)
        f_new = objective(a_new[None])[0]
        if not f_new > f:
            break
        a, f = a_new, f_new
    return a, evaluations


@pytest.mark.parametrize("task", ["pendulum-swingup", "arm-regulator"])
def test_next_state_search_equals_the_plain_search_with_fewer_evaluations(task):
    """On RBF-LSTD critics with random weights and random local models, the search returns
    the plain search's action bit for bit, and skips the evaluations of steps that leave
    the action where it is (at the box's edge, or without a concave model)."""
    from lrsel.agents.groups import make_rbf
    from lrsel.critics import LstdCritic

    spec = load_spec(task)
    rng = np.random.default_rng(11)
    n, m = spec.state_dim, spec.action_dim
    features = make_rbf(agent_class("vgbp-lstd").resolve_params(spec))
    critic = LstdCritic(features)
    reward = QuadraticReward.from_spec(spec)
    low, high = spec.action_low, spec.action_high
    fewer = 0
    for trial in range(150):
        critic.system.theta = rng.standard_normal(critic.n_features) * 10.0 ** (trial % 4)
        s = features.grid.low + (features.grid.high - features.grid.low) * rng.random(n)
        beta_s = np.eye(n) + 0.05 * rng.standard_normal((n, n))
        beta_a = rng.standard_normal((n, m)) * 10.0 ** rng.uniform(-3, 0)
        beta_b = 0.01 * rng.standard_normal(n)
        start = rng.uniform(2 * low, 2 * high)
        args = (s, beta_s, beta_a, beta_b, critic, reward, 0.97, low, high)
        counted = []
        values = critic.batch_values
        critic.batch_values = lambda X: counted.append(1) or values(X)  # noqa: B023
        got = next_state_action(*args, start=start)
        del critic.batch_values
        want, evaluations = plain_next_state_action(*args, start=start)
        assert np.array_equal(got, want), (trial, got, want)
        assert len(counted) <= evaluations
        fewer += len(counted) < evaluations
    assert fewer > 10, fewer  # the skipped evaluations were exercised


def test_next_state_search_still_refuses_a_non_finite_model():
    """A NaN in the local model goes to the critic's checked queries, which name it."""
    from lrsel.agents.groups import make_rbf
    from lrsel.critics import LstdCritic

    spec = load_spec("pendulum-swingup")
    critic = LstdCritic(make_rbf(agent_class("vgbp-lstd").resolve_params(spec)))
    reward = QuadraticReward.from_spec(spec)
    beta_a = np.array([[0.0], [np.nan]])
    with pytest.raises(ValueError, match="non-finite"):
        next_state_action(
            np.zeros(2), np.eye(2), beta_a, np.zeros(2), critic, reward, 0.97,
            spec.action_low, spec.action_high, start=np.zeros(1),
        )  # fmt: skip


def test_first_order_form_approaches_lqr_as_the_period_shrinks():
    """Doya (2000): with rewards and discount scaled to the period, the one-step linearised
    action converges to the optimal one as dt → 0; the gain error falls ~linearly in dt."""
    errors = []
    periods = [0.03, 0.01, 0.003, 0.001]
    for dt in periods:
        gamma = 0.97 ** (dt / 0.03)
        Q, P = np.diag([5.0, 0.1]) * dt / 0.03, np.diag([1.0]) * dt / 0.03
        A, B, S, gain = lqr(dt, gamma, Q, P)
        # a = ½γP⁻¹Bᵀ∂V/∂sᵀ is linear in s: its gain is the response to unit states.
        fo_gain = -np.column_stack(
            [first_order_action(-2 * S @ e, B, np.diag(P), gamma) for e in np.eye(2)]
        )
        errors.append(np.linalg.norm(fo_gain - gain) / np.linalg.norm(gain))
    assert np.all(np.diff(errors) < 0)
    assert errors[-1] < 0.05 and errors[0] > 3 * errors[-1]
    slope = np.polyfit(np.log(periods), np.log(errors), 1)[0]
    assert 0.7 < slope < 1.3, errors


def make_agent(name="vgbp-lstd", task="pendulum-swingup", seed=0, **overrides):
    spec = load_spec(task)
    cls = agent_class(name)
    return cls(spec, cls.resolve_params(spec, overrides), np.random.default_rng(seed))


def test_vgbp_lstd_learns_to_swing_up():
    spec = load_spec("pendulum-swingup")
    params = agent_class("vgbp-lstd").resolve_params(spec)
    rows = run_repetition(RunConfig("pendulum-swingup", "vgbp-lstd", params, trials=30, seed=3), 0)
    returns = np.array([r[1] for r in rows])
    zero_return = -100 * 5 * np.pi**2  # hanging still for 100 steps
    assert returns[:3].mean() < -3000
    assert returns[-5:].mean() > zero_return + 2500, returns


def drive(agent, task="pendulum-swingup", steps=40, seed=0):
    """Feed the agent a fixed random trajectory of the real env; return its actions."""
    import lrsel

    env = lrsel.load(task)
    rng = np.random.default_rng(seed)
    ts = env.reset()
    s = ts.observation["state"]
    agent.begin_trial(s)
    actions = []
    for _ in range(steps):
        a = agent.act(s)
        actions.append(a)
        ts = env.step(rng.uniform(env.action_spec().minimum, env.action_spec().maximum))
        agent.observe(s, a, ts.reward, ts.observation["state"], False)
        s = ts.observation["state"]
    agent.end_trial()
    return np.array(actions)


@pytest.mark.parametrize("name", ["vgbp-lstd", "vgbp-td", "vgbp-llr"])
def test_greedy_mode_neither_explores_nor_learns(name, tmp_path):
    agent = make_agent(name)
    for trial in range(3):
        drive(agent, seed=trial)
    agent.save(tmp_path / "a.pkl")
    probe = [np.array([2.0, 3.0]), np.array([-1.0, -8.0]), np.array([0.3, 0.5])]
    agent.greedy = True
    before = [agent.act(s) for s in probe]
    state_before = (agent.critic.value(probe[0]), len(agent.model))
    drive(agent, seed=9)
    after = [agent.act(s) for s in probe]
    assert np.array_equal(before, after)
    assert (agent.critic.value(probe[0]), len(agent.model)) == state_before
    assert np.array_equal(before, [agent.greedy_action(s) for s in probe])  # no noise

    loaded = type(agent).load(tmp_path / "a.pkl")
    loaded.greedy = True
    assert np.array_equal([loaded.act(s) for s in probe], before)


def test_next_state_form_runs_on_the_arm():
    agent = make_agent("vgbp-lstd", "arm-regulator", action_form="next_state")
    actions = drive(agent, "arm-regulator", steps=30)
    assert np.all(np.abs(actions) <= 0.1 + 1e-12)
    assert np.isfinite(actions).all()
