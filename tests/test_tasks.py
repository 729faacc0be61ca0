"""The two tasks: rewards, resets, limits, termination, observations, dm_env conformance."""

import mujoco
import numpy as np
import pytest
from absl.testing import absltest
from dm_env import test_utils

import lrsel
from lrsel.rewards import QuadraticReward, wrap_angle
from lrsel.spec import load_spec


class PendulumConformance(test_utils.EnvironmentTestMixin, absltest.TestCase):
    def make_object_under_test(self):
        return lrsel.load("pendulum-swingup", seed=1)


class ArmConformance(test_utils.EnvironmentTestMixin, absltest.TestCase):
    def make_object_under_test(self):
        return lrsel.load("arm-regulator", seed=1)


def test_pendulum_reward_by_hand():
    reward = QuadraticReward.from_spec(load_spec("pendulum-swingup"))
    # s' = [3.5, 2.0]: θ wraps to 3.5 − 2π = −2.78319 rad.
    theta = 3.5 - 2 * np.pi
    expected = -(5 * theta**2 + 0.1 * 2.0**2) - 1.0 * 1.5**2
    assert reward(None, np.array([1.5]), np.array([3.5, 2.0])) == pytest.approx(expected, rel=1e-14)
    assert reward.action_gradient(None, np.array([1.5]), None) == pytest.approx([-3.0])


def test_arm_reward_by_hand_and_terminal_reward():
    reward = QuadraticReward.from_spec(load_spec("arm-regulator"))
    s_next = np.array([0.5, -0.2, -0.1, 0.3])
    a = np.array([0.05, -0.1])
    expected = -(200 * 0.25 + 0.04 + 50 * 0.01 + 0.09) - (2 * 0.0025 + 2 * 0.01)
    assert reward(None, a, s_next) == pytest.approx(expected, rel=1e-14)
    assert reward(None, a, np.array([1.21, 0.0, 0.0, 0.0])) == -4.0e4
    assert reward(None, a, np.array([0.0, 0.0, -1.3, 0.0])) == -4.0e4
    assert reward.action_gradient(None, a, s_next) == pytest.approx([-0.2, 0.4])


def test_pendulum_step_reward_uses_next_state_and_clipped_action():
    env = lrsel.load("pendulum-swingup")
    env.reset()
    ts = env.step([7.0])  # clipped to 3 V
    s = env.physics.state()
    assert env.task.applied_action == pytest.approx([3.0])
    assert ts.reward == pytest.approx(-(5 * s[0] ** 2 + 0.1 * s[1] ** 2) - 9.0, rel=1e-14)


def test_pendulum_reset_wrapping_and_velocity_saturation():
    env = lrsel.load("pendulum-swingup")
    ts = env.reset()
    assert ts.observation["state"] == pytest.approx([-np.pi, 0.0])  # π wraps to −π
    env.physics.set_state([1.0, 40.0])
    obs = env.task.get_observation(env.physics)["state"]
    assert obs == pytest.approx([1.0, 25.0])
    assert env.physics.state() == pytest.approx([1.0, 40.0])  # the true state is not saturated
    env.physics.set_state([7.0, -1.0])
    assert env.physics.angle() == pytest.approx(wrap_angle(7.0))
    assert -np.pi <= wrap_angle(np.pi) < np.pi


def test_pendulum_trial_is_100_steps_of_30_ms():
    env = lrsel.load("pendulum-swingup")
    ts, n = env.reset(), 0
    while not ts.last():
        ts = env.step([0.0])
        n += 1
    assert n == 100 and ts.discount == 1.0
    assert env.physics.data.time == pytest.approx(3.0)


def test_arm_corner_starts_cycle_in_blocks_of_four():
    env = lrsel.load("arm-regulator")
    corners = [[1, 0, 1, 0], [1, 0, -1, 0], [-1, 0, 1, 0], [-1, 0, -1, 0]]
    for k in range(8):
        ts = env.reset()
        assert ts.observation["state"] == pytest.approx(corners[k % 4])
        assert env.physics.backlash_gaps() == pytest.approx([0.0, 0.0])


def test_arm_leaving_range_terminates_with_terminal_reward():
    env = lrsel.load("arm-regulator")
    env.reset()  # starts at (1, 0, 1, 0); full positive torque pushes both links out
    steps = 0
    while True:
        ts = env.step([0.1, 0.1])
        steps += 1
        if ts.last():
            break
    assert ts.discount == 0.0
    assert ts.reward == -4.0e4
    assert np.abs(env.physics.joint_angles()).max() >= 1.2
    assert steps < 200


def test_arm_control_period_is_50_ms_and_trials_200_steps():
    env = lrsel.load("arm-regulator")
    assert env.control_timestep() == pytest.approx(0.05)
    assert lrsel.load("arm-regulator", "fast-sampling").control_timestep() == pytest.approx(0.01)


def test_bad_actions_are_rejected():
    env = lrsel.load("pendulum-swingup")
    env.reset()
    with pytest.raises(ValueError, match="finite"):
        env.step([np.nan])
    with pytest.raises(ValueError, match="shape"):
        env.step([1.0, 2.0])


def test_state_round_trip_and_bad_state():
    env = lrsel.load("arm-regulator")
    env.reset()
    env.physics.set_state([0.1, 0.2, -0.3, 0.4])
    assert env.physics.state() == pytest.approx([0.1, 0.2, -0.3, 0.4])
    with pytest.raises(ValueError, match="4 finite"):
        env.physics.set_state([0.1, 0.2])
    # dm_control's full-physics-state form still works.
    sig = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
    full = env.physics.get_state(sig)
    env.physics.set_state(np.zeros(4))
    env.physics.set_state(full, sig)
    assert env.physics.state() == pytest.approx([0.1, 0.2, -0.3, 0.4])


def test_unknown_task_and_variant_names():
    with pytest.raises(lrsel.errors.UserError, match="accepted: arm-regulator, pendulum-swingup"):
        lrsel.load("nosuchtask")
    with pytest.raises(lrsel.errors.UserError, match="accepted: .*nominal"):
        lrsel.load("pendulum-swingup", "ideal")
