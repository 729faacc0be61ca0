"""models/pendulum.xml against Table 4-1 and an independent integration of eq. 4-11."""

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import lrsel

# Table 4-1, typed in here independently of the MJCF.
J, M, G, L, B, K, R = 1.91e-4, 5.50e-2, 9.81, 4.20e-2, 3.0e-6, 5.36e-2, 9.50


def eq_4_11(t, s, u):
    theta, omega = s
    return [omega, (M * G * L * np.sin(theta) - (B + K**2 / R) * omega + K / R * u) / J]


def max_error_over_trial(actions: np.ndarray, theta0: float) -> tuple[float, float]:
    """Max |θ_mujoco − θ_ode| over the 100 control steps, and the closest approach to upright."""
    env = lrsel.load("pendulum-swingup")
    env.reset()
    env.physics.set_task_state([theta0, 0.0])
    s = np.array([theta0, 0.0])
    err, closest = 0.0, np.pi
    for u in actions:
        env.step([u])
        sol = solve_ivp(eq_4_11, (0.0, 0.03), s, args=(u,), method="DOP853", rtol=1e-12, atol=1e-12)
        s = sol.y[:, -1]
        err = max(err, abs(env.physics.data.qpos[0] - s[0]))
        closest = min(closest, abs(lrsel.rewards.wrap_angle(s[0])))
    return err, closest


def test_inertia_gravity_and_motor_torque_are_table_4_1():
    env = lrsel.load("pendulum-swingup")
    m, d = env.physics.model.ptr, env.physics.data.ptr
    full = np.zeros((1, 1))
    d.qpos[0], d.qvel[0], d.ctrl[0] = 0.7, -3.0, 2.2
    mujoco.mj_forward(m, d)
    mujoco.mj_fullM(m, d, full)
    assert full[0, 0] == pytest.approx(J, rel=1e-12)
    # qfrc_bias holds −(gravity torque); joint damping is applied as passive force.
    assert -d.qfrc_bias[0] == pytest.approx(M * G * L * np.sin(0.7), rel=1e-12)
    assert d.qfrc_passive[0] == pytest.approx(-B * -3.0, rel=1e-12)
    assert d.actuator_force[0] == pytest.approx(K / R * 2.2 - K**2 / R * -3.0, rel=1e-12)


def test_voltage_is_clamped_to_three_volts_in_the_physics():
    env = lrsel.load("pendulum-swingup")
    env.physics.set_task_state([0.0, 0.0])
    env.physics.data.ctrl[0] = 10.0
    mujoco.mj_forward(env.physics.model.ptr, env.physics.data.ptr)
    assert env.physics.motor_torque() == pytest.approx(K / R * 3.0)


def test_matches_eq_4_11_under_a_swing_through_upright():
    # ±3 V square wave with a 0.6 s period from hanging down: resonant pumping that carries
    # the pole over the top several times.
    k = np.arange(100)
    bang = np.where((k * 0.03) % 0.6 < 0.3, 3.0, -3.0)
    err, closest = max_error_over_trial(bang, np.pi)
    assert closest < 0.1, "the sequence must pass near upright to be a hard test"
    assert err < 1e-4


def test_matches_eq_4_11_under_random_voltages_near_upright():
    u = np.random.default_rng(0).uniform(-3.0, 3.0, 100)
    err, _ = max_error_over_trial(u, 0.3)
    assert err < 1e-4
