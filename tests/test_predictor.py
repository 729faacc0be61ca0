"""The model predictor (lrsel.predictor): exact with the true dynamics under a pure delay,
inert when off or with no delay, and wired to the variant's declared delay."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import lrsel
from lrsel.agents import agent_class
from lrsel.experiment import RunConfig, new_agent, run_repetition
from lrsel.predictor import ModelPredictor
from lrsel.rewards import wrap_angle
from lrsel.spec import load_spec

# Table 4-1, typed in independently of the MJCF (as tests/test_pendulum_model.py).
J, M, G, L, B, K, R = 1.91e-4, 5.50e-2, 9.81, 4.20e-2, 3.0e-6, 5.36e-2, 9.50


def true_step(s: np.ndarray, a: np.ndarray) -> np.ndarray:
    """One 0.03 s control step of eq. 4-11 with the voltage held (an ``ideal`` model)."""
    u = float(np.clip(a[0], -3.0, 3.0))

    def f(t, x):
        return [x[1], (M * G * L * np.sin(x[0]) - (B + K**2 / R) * x[1] + K / R * u) / J]

    x = solve_ivp(f, (0.0, 0.03), s, method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
    return np.array([wrap_angle(x[0]), x[1]])


@pytest.mark.parametrize("delay", [1, 2])
def test_prediction_with_true_dynamics_is_the_undelayed_state(delay):
    env = lrsel.load("pendulum-swingup", f"delay={delay}")
    pred = ModelPredictor(true_step, delay, 1, np.array([-3.0]), np.array([3.0]))
    pred.reset()
    rng = np.random.default_rng(delay)
    s = env.reset().observation["state"]
    predicted, measured = [], [s]
    for k in range(60):
        predicted.append(pred.predict(s))
        a = rng.uniform(-3.0, 3.0, 1) if k % 10 < 5 else np.array([3.0])
        pred.send(a)
        s = env.step(a).observation["state"]
        measured.append(s)
    # the action chosen at k acts from s(k + d): the prediction at k must be that state
    P = np.array(predicted[: 60 - delay])
    S = np.array(measured[delay:60])
    err = np.abs(wrap_angle(P[:, 0] - S[:, 0])).max(), np.abs(P[:, 1] - S[:, 1]).max()
    assert err[0] < 2e-7 and err[1] < 4e-6  # measured 4e-8, 8e-7: RK4 at 5 ms vs DOP853
    moved = np.abs(S[:, 1] - np.array(measured[: 60 - delay])[:, 1]).max()
    assert moved > 1.0  # the delay matters: the measured state is far from the predicted


def test_send_returns_what_the_plant_applies():
    pred = ModelPredictor(lambda s, a: s + a, 2, 1, np.array([-1.0]), np.array([1.0]))
    pred.reset()
    applied = [pred.send(np.array([x]))[0] for x in (0.5, 2.0, -0.25, 0.1)]
    assert applied == [0.0, 0.0, 0.5, 1.0]  # zeros for d steps, then clipped, in order
    np.testing.assert_allclose(pred.predict(np.array([0.0])), [-0.25 + 0.1])
    assert ModelPredictor(lambda s, a: s + a, 0, 1, [-1.0], [1.0]).send(np.array([5.0])) == 1.0


def test_steps_default_to_the_variant_delay():
    spec = load_spec("pendulum-swingup")
    params = agent_class("vgbp-lstd").resolve_params(spec, {"predictor": "model"})
    for variant, d in (("nominal", 0), ("setup", 1), ("delay=2", 2)):
        agent = new_agent(RunConfig("pendulum-swingup", "vgbp-lstd", params, variant), 0)
        assert agent.predictor.steps == d
    params = agent_class("mlac").resolve_params(spec, {"predictor": "model", "predictor_steps": 3})
    agent = new_agent(RunConfig("pendulum-swingup", "mlac", params, "setup"), 0)
    assert agent.predictor.steps == 3


def test_predictor_without_delay_changes_nothing():
    spec = load_spec("pendulum-swingup")
    curves = []
    for over in ({}, {"predictor": "model"}):
        p = agent_class("vgbp-lstd").resolve_params(spec, over)
        rows = run_repetition(RunConfig("pendulum-swingup", "vgbp-lstd", p, trials=3), 0)
        curves.append([r[1] for r in rows])
    assert curves[0] == curves[1]  # bit for bit


def test_model_learns_from_the_applied_action_under_delay():
    spec = load_spec("pendulum-swingup")
    for name in ("vgbp-llr", "mlac"):
        p = agent_class(name).resolve_params(spec, {"predictor": "model"})
        agent = new_agent(RunConfig("pendulum-swingup", name, p, "delay=1"), 0)
        env = lrsel.load("pendulum-swingup", "delay=1")
        s = env.reset().observation["state"]
        agent.begin_trial(s)
        sent = []
        for _ in range(12):
            a = agent.act(s)
            sent.append(np.clip(a, -3, 3))
            s2 = env.step(a).observation["state"]
            agent.observe(s, a, 0.0, s2, False)
            s = s2
        stored = agent.model.llr.memory.X[:12, 2]
        np.testing.assert_array_equal(stored, [0.0] + [x[0] for x in sent[:11]])
