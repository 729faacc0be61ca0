"""MLAC, Sarsa and Q-learning: the TD-control updates against exact dynamic programming on a
small MDP, and the agents learning the pendulum swing-up."""

from __future__ import annotations

import learning
import numpy as np
import pytest

from lrsel.agents import agent_class
from lrsel.agents.value_based import discrete_actions, epsilon_schedule
from lrsel.critics.action_values import LinearActionValues
from lrsel.experiment import RunConfig, run_repetition
from lrsel.policies import EpsilonGreedy
from lrsel.spec import load_spec

ZERO_ACTION_RETURN = -4934.8  # pendulum, THESIS-AC §0.6 M6


def random_mdp(seed: int = 4, n_s: int = 4, n_a: int = 3):
    rng = np.random.default_rng(seed)
    P = rng.dirichlet(np.ones(n_s), size=(n_s, n_a))  # P[s, a, s']
    R = rng.uniform(-1.0, 1.0, size=(n_s, n_a))  # expected reward of (s, a)
    return P, R


def value_iteration(P, R, gamma, epsilon=0.0, sweeps=2000) -> np.ndarray:
    """Q = R + γ P [(1 − ε) max Q + ε mean Q]: Q* for ε = 0, else the values of the policy
    that is ε-greedy in its own values (eq. 2-20 and its ε-soft form); a contraction."""
    Q = np.zeros_like(R)
    for _ in range(sweeps):
        V = (1.0 - epsilon) * Q.max(axis=1) + epsilon * Q.mean(axis=1)
        Q = R + gamma * P @ V
    return Q


def run_tabular(P, R, gamma, rule: str, epsilon: float, steps: int, seed: int = 0):
    """Drive ``LinearActionValues`` (the agents' update) with one-hot features: rewards
    R(s, a) + uniform noise of ±0.1, step size 1/n(s, a)^0.7 (Robbins–Monro), the next
    action from ``EpsilonGreedy`` (the agents' exploration)."""
    n_s, n_a = R.shape
    q = LinearActionValues(n_s, n_a, alpha=1.0, gamma=gamma, lam=0.0)
    policy = EpsilonGreedy(n_a, epsilon)
    rng = np.random.default_rng(seed)
    eye = np.eye(n_s)
    visits = np.zeros((n_s, n_a))
    s = 0
    a = policy.choose(q.values(eye[s]), rng)
    cum = np.cumsum(P, axis=2)
    for _ in range(steps):
        s2 = min(int(np.searchsorted(cum[s, a], rng.random())), n_s - 1)
        r = R[s, a] + rng.uniform(-0.1, 0.1)
        a2 = policy.choose(q.values(eye[s2]), rng)
        visits[s, a] += 1
        alpha = visits[s, a] ** -0.7
        if rule == "sarsa":
            q.sarsa(eye[s], a, r, eye[s2], a2, alpha=alpha)
        else:
            q.q_learning(eye[s], a, r, eye[s2], a2, alpha=alpha)
        s, a = s2, a2
    return q.theta.T  # Q[s, a]


@pytest.mark.slow
def test_q_learning_converges_to_q_star():
    P, R = random_mdp()
    gamma = 0.8
    Q_star = value_iteration(P, R, gamma)
    # off-policy: uniformly random behaviour (ε = 1) still learns the optimal values
    Q = run_tabular(P, R, gamma, "q", epsilon=1.0, steps=40_000)
    np.testing.assert_allclose(Q, Q_star, atol=0.03)  # |Q*| up to 2.5: about 1 %
    assert (Q.argmax(axis=1) == Q_star.argmax(axis=1)).all()


@pytest.mark.slow
def test_sarsa_with_fixed_epsilon_converges_to_the_epsilon_greedy_values():
    P, R = random_mdp()
    gamma, eps = 0.8, 0.5
    Q_eps = value_iteration(P, R, gamma, epsilon=eps)
    Q_star = value_iteration(P, R, gamma)
    assert np.abs(Q_eps - Q_star).max() > 1.0  # the two targets are far apart
    early = np.abs(run_tabular(P, R, gamma, "sarsa", eps, steps=5_000) - Q_eps).max()
    Q = run_tabular(P, R, gamma, "sarsa", eps, steps=40_000)
    late = np.abs(Q - Q_eps).max()
    # converging: the error shrinks with the steps (≈ n^-1/2 of a stochastic approximation)
    assert late < 0.06 and late < 0.6 * early
    assert np.abs(Q - Q_star).max() > 1.0  # and it is not Q*


def test_epsilon_schedule_and_action_sets_are_the_thesis_ones():
    # eq. 6-40: 1 in trial 1, 0.96^56 = 0.1017 in trial 57, the floor 0.1 from trial 58
    assert epsilon_schedule(1, 0.96, 0.1) == 1.0
    assert epsilon_schedule(57, 0.96, 0.1) == pytest.approx(0.1017, abs=5e-5)
    assert epsilon_schedule(58, 0.96, 0.1) == 0.1
    np.testing.assert_array_equal(discrete_actions([-3.0], [3.0], 3), [[-3.0], [0.0], [3.0]])
    arm = discrete_actions([-0.1, -0.1], [0.1, 0.1], 3)
    assert arm.shape == (9, 2) and {tuple(a) for a in arm} == {
        (x, y) for x in (-0.1, 0.0, 0.1) for y in (-0.1, 0.0, 0.1)
    }
    spec = load_spec("pendulum-swingup")
    agent = agent_class("sarsa").build(spec, {}, rng=0)
    assert agent.q.theta.shape == (3, 400)  # 20×20 RBFs per action, θ ∈ R^1200


def test_sarsa_acts_with_the_action_it_bootstrapped_from():
    spec = load_spec("pendulum-swingup")
    agent = agent_class("sarsa").build(spec, {}, rng=1)
    s = np.array([np.pi, 0.0])
    agent.begin_trial(s)
    bootstrapped = None
    for k in range(30):
        a = agent.act(s)
        if bootstrapped is not None:  # the a' of the last TD target is the action taken now
            assert np.array_equal(a, agent.actions[bootstrapped])
        s2 = np.array([np.pi - 0.01 * (k + 1), -0.3 * (k + 1)])
        agent.observe(s, a, -5.0, s2, False)
        bootstrapped = agent._next[2]
        s = s2
    assert agent.policy.epsilon == 1.0  # trial 1 of eq. 6-40: every action is random


def test_mlac_actor_update_moves_the_neighbours_and_the_new_sample_only():
    spec = load_spec("pendulum-swingup")
    agent = agent_class("mlac").build(spec, {"actor_k": 4}, rng=0)
    rng = np.random.default_rng(2)
    for x in rng.uniform([-3, -20], [3, 20], size=(30, 2)):
        agent.actor.add(x, rng.uniform(-1, 1, 1))
    mem = agent.actor.memory
    s = np.array([0.2, 1.0])
    # the 4 nearest under W = diag(1, 0.1) with the angle wrapped, by a direct computation
    d = np.abs(mem.X[:30] - s)
    d[:, 0] = np.minimum(d[:, 0], 2 * np.pi - d[:, 0])
    near = np.argsort(((d * [1.0, 0.1]) ** 2).sum(axis=1))[:4]
    before = mem.Y[:30].copy()
    agent._update_actor(s, np.array([2.9]), np.array([0.5]), agent._policy(s)[1])
    after = mem.Y[:31]
    expected = before.copy()
    expected[near] = np.clip(expected[near] + 0.5, -3, 3)
    np.testing.assert_array_equal(after[:30], expected)
    assert after[30, 0] == 3.0  # the new sample 2.9 + 0.5, clipped to the action box
    assert agent.actor_updates == 1


@pytest.mark.slow
def test_mlac_learns_the_swing_up():
    learning.assert_one_repetition_passes("mlac-swing-up")


@pytest.mark.slow
def test_sarsa_learns_the_swing_up():
    learning.assert_one_repetition_passes("sarsa-swing-up")


def test_mlac_recording_shows_critic_actor_and_model_samples(tmp_path):
    pytest.importorskip("rerun")
    from test_inspect import read_rrd, rows_of

    from lrsel.inspect.recording import RerunRecorder, Sink

    spec = load_spec("pendulum-swingup")
    params = agent_class("mlac").resolve_params(spec)
    path = tmp_path / "mlac.rrd"
    cfg = RunConfig("pendulum-swingup", "mlac", params, trials=2)
    run_repetition(cfg, 0, observer=RerunRecorder(Sink("file", str(path))))
    data = read_rrd(path)
    assert "/maps/value/image" in data and "/maps/policy/u/image" in data
    for name in ("critic", "actor", "process\\ model"):
        points = rows_of(data[f"/maps/value/samples/{name}"], "Points2D:positions")
        assert len(points[-1]) > 0  # the samples after the last trial
