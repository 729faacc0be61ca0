"""models/arm.xml: the rigid core against the manipulator equations, backlash and friction."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import lrsel

# Table 6-3 (lengths, masses, centres of mass) and the documented thin-rod link inertias.
L1 = 0.1
M1, M2 = 0.125, 0.05
C1, C2 = 0.04, 0.06
I1, I2 = M1 * 0.1**2 / 12, M2 * 0.1**2 / 12
DELTA = 0.01  # backlash half-width, rad
F_GEARBOX = 0.03  # gearbox Coulomb friction, N m


def manipulator(t, x, tau):
    """Textbook planar two-link arm, ψ2 relative to link 1 (e.g. Spong, ch. 7)."""
    q1, dq1, q2, dq2 = x
    c, s = np.cos(q2), np.sin(q2)
    m11 = I1 + I2 + M1 * C1**2 + M2 * (L1**2 + C2**2 + 2 * L1 * C2 * c)
    m12 = I2 + M2 * (C2**2 + L1 * C2 * c)
    m22 = I2 + M2 * C2**2
    h = M2 * L1 * C2 * s
    coriolis = np.array([-h * (2 * dq1 * dq2 + dq2**2), h * dq1**2])
    ddq = np.linalg.solve([[m11, m12], [m12, m22]], np.asarray(tau) - coriolis)
    return [dq1, ddq[0], dq2, ddq[1]]


def test_ideal_arm_matches_manipulator_equations():
    env = lrsel.load("arm-regulator", "ideal")
    env.reset()
    x = np.array([0.3, 0.0, -0.2, 0.0])
    env.physics.set_task_state(x)
    t = np.arange(60) * 0.05  # 3 s of control steps
    # Zero-mean torques (N m) small enough to keep the frictionless arm off its stops.
    taus = np.stack([6e-4 * np.cos(2 * np.pi * t / 1.3), -1e-4 * np.cos(2 * np.pi * t / 0.9)], 1)
    err, travel = 0.0, 0.0
    for tau in taus:
        env.step(tau)
        x = solve_ivp(
            manipulator, (0, 0.05), x, args=(tau,), method="DOP853", rtol=1e-12, atol=1e-12
        ).y[:, -1]
        got = env.physics.task_state()
        err = max(err, abs(got[0] - x[0]), abs(got[2] - x[2]))
        travel = max(travel, abs(x[2] + 0.2))
        assert np.all(np.abs(x[[0, 2]]) < 1.15), "stay clear of the joint stops"
    assert travel > 0.3, "link 2 must move (coupling is exercised)"
    assert err < 1e-4


def settle(physics, tau, seconds):
    physics.data.ctrl[:] = tau
    n = int(round(seconds / physics.model.opt.timestep))
    trace = np.empty((n, 2))
    for k in range(n):
        physics.step()
        trace[k] = physics.motor_angles()[0], physics.joint_angles()[0]
    return trace


def test_backlash_dead_zone_on_torque_reversal():
    env = lrsel.load("arm-regulator")
    env.reset()
    p = env.physics
    p.set_task_state([0.0, 0.0, 0.0, 0.0])
    # At rest after driving forward: the motor leads the link, the gap closed at −δ.
    # (Stopping a forward drive does not leave it there: the link coasts across the gap.)
    p.named.data.qpos["motor1"] = DELTA
    p.forward()
    assert p.backlash_gaps()[0] == pytest.approx(-DELTA)
    motor0, link0 = p.motor_angles()[0], p.joint_angles()[0]
    trace = settle(p, [-0.05, 0.0], 1.0)
    link_moved = np.abs(trace[:, 1] - link0) > 1e-3
    first = int(np.argmax(link_moved))
    assert link_moved.any(), "the link must follow once the gap is crossed"
    motor_travel = motor0 - trace[first, 0]
    # The motor crosses the whole 2δ gap before the link moves by 1 mrad ...
    assert motor_travel == pytest.approx(2 * DELTA, abs=2e-3)
    # ... and then the link follows the motor.
    assert link0 - trace[-1, 1] > 0.1
    assert p.backlash_gaps()[0] == pytest.approx(DELTA, abs=1e-3)


def test_coulomb_friction_holds_below_and_breaks_away_above():
    env = lrsel.load("arm-regulator")
    env.reset()
    p = env.physics
    p.set_task_state([0.2, 0.0, -0.3, 0.0])
    before = p.task_state()
    settle(p, [0.8 * F_GEARBOX, -0.8 * F_GEARBOX], 2.0)
    moved = p.task_state() - before
    assert np.all(np.abs(moved[[0, 2]]) < 1e-4), moved
    assert np.all(np.abs(p.motor_angles() - np.array([0.2, -0.3])) < 1e-4)
    settle(p, [1.5 * F_GEARBOX, -1.5 * F_GEARBOX], 1.0)
    assert p.task_state()[0] - before[0] > 0.05 and before[2] - p.task_state()[2] > 0.05


def test_ideal_variant_removes_rotors_friction_and_armature():
    nominal = lrsel.load("arm-regulator").physics.model
    ideal = lrsel.load("arm-regulator", "ideal").physics.model
    assert (nominal.nv, ideal.nv) == (4, 2)
    assert ideal.ntendon == 0
    assert np.all(ideal.dof_frictionloss == 0) and np.all(ideal.dof_armature == 0)
    assert np.all(ideal.dof_damping == 0)
    assert nominal.dof_frictionloss.max() == pytest.approx(F_GEARBOX)


def test_joint_range_and_torque_limits():
    m = lrsel.load("arm-regulator").physics.model
    for name in ("psi1", "psi2"):
        assert list(m.joint(name).range) == [-1.2, 1.2]
    assert np.all(m.actuator_ctrlrange == [[-0.1, 0.1], [-0.1, 0.1]])
    assert np.all(m.tendon_range == [[-DELTA, DELTA], [-DELTA, DELTA]])
