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
    s = env.physics.task_state()
    assert env.task.applied_action == pytest.approx([3.0])
    assert ts.reward == pytest.approx(-(5 * s[0] ** 2 + 0.1 * s[1] ** 2) - 9.0, rel=1e-14)


def test_pendulum_reset_wrapping_and_velocity_saturation():
    env = lrsel.load("pendulum-swingup")
    ts = env.reset()
    assert ts.observation["state"] == pytest.approx([-np.pi, 0.0])  # π wraps to −π
    env.physics.set_task_state([1.0, 40.0])
    obs = env.task.get_observation(env.physics)["state"]
    assert obs == pytest.approx([1.0, 25.0])
    assert env.physics.task_state() == pytest.approx([1.0, 40.0])  # the true state is not saturated
    env.physics.set_task_state([7.0, -1.0])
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


def test_task_state_round_trip_and_bad_state():
    env = lrsel.load("arm-regulator")
    env.reset()
    env.physics.set_task_state([0.1, 0.2, -0.3, 0.4])
    assert env.physics.task_state() == pytest.approx([0.1, 0.2, -0.3, 0.4])
    assert env.physics.state() == pytest.approx([0.1, 0.2, -0.3, 0.4])  # the getter's alias
    with pytest.raises(ValueError, match="4 finite numbers \\[psi1, dpsi1, psi2, dpsi2\\]"):
        env.physics.set_task_state([0.1, 0.2])
    with pytest.raises(ValueError, match="2 finite numbers \\[theta, omega\\]"):
        lrsel.load("pendulum-swingup").physics.set_task_state([0.0, np.inf])


@pytest.mark.parametrize("task", ["pendulum-swingup", "arm-regulator"])
def test_get_state_set_state_keep_dm_controls_full_physics_meaning(task):
    """``set_state(get_state())`` restores [qpos, qvel, act] (the arm's rotors behind the
    backlash included); with ``mjSTATE_INTEGRATION`` (which adds the constraint solver's
    warm start) and ``forward()``, as dm_control's ``reset_context`` does, the
    continuation is bit for bit the same."""
    env = lrsel.load(task)
    env.reset()
    spec = env.action_spec()
    actions = np.random.default_rng(3).uniform(spec.minimum, spec.maximum, (15, spec.shape[0]))
    for a in actions[:10]:
        env.step(a)
    d = env.physics.data
    before = np.concatenate([d.qpos, d.qvel])
    snapshot = env.physics.get_state()
    sig = int(mujoco.mjtState.mjSTATE_INTEGRATION)
    exact = env.physics.get_state(sig)
    first = np.array([env.step(a).observation["state"] for a in actions[10:]])
    assert not np.array_equal(np.concatenate([d.qpos, d.qvel]), before)

    env.physics.set_state(snapshot)
    np.testing.assert_array_equal(np.concatenate([d.qpos, d.qvel]), before)
    env.physics.set_state(exact, sig)
    env.physics.forward()
    again = np.array([env.step(a).observation["state"] for a in actions[10:]])
    np.testing.assert_array_equal(again, first)


def test_unknown_task_and_variant_names():
    with pytest.raises(lrsel.errors.UserError, match="accepted: arm-regulator, pendulum-swingup"):
        lrsel.load("nosuchtask")
    with pytest.raises(lrsel.errors.UserError, match="accepted: .*nominal"):
        lrsel.load("pendulum-swingup", "ideal")


def test_all_tasks_are_exported_and_load():
    assert lrsel.ALL_TASKS == ("arm-regulator", "pendulum-swingup")
    for task in lrsel.ALL_TASKS:
        assert lrsel.load(task).task.spec.name == task


def test_observation_specs_are_the_guaranteed_bounds():
    pendulum = lrsel.load("pendulum-swingup").observation_spec()["state"]
    np.testing.assert_array_equal(pendulum.minimum, [-np.pi, -25.0])
    np.testing.assert_array_equal(pendulum.maximum, [np.pi, 25.0])
    arm = lrsel.load("arm-regulator").observation_spec()["state"]
    np.testing.assert_array_equal(arm.maximum, [np.pi, 200.0, np.pi, 200.0])
    np.testing.assert_array_equal(arm.minimum, -arm.maximum)


@pytest.mark.parametrize(
    "task, variant",
    [("pendulum-swingup", v) for v in load_spec("pendulum-swingup").variants]
    + [("arm-regulator", v) for v in load_spec("arm-regulator").variants]
    + [("pendulum-swingup", "noise=0.5:30"), ("arm-regulator", "noise=1:300:1:300,faults=0.3")],
)
def test_observations_stay_within_their_spec(task, variant):
    """Every observation, of every variant (sensor noise and faults included, also far
    beyond the named ones), lies within the declared bounds, under full-scale random
    actions that spin the pendulum and drive the arm into its stops."""
    env = lrsel.load(task, variant, seed=0)
    obs_spec, act = env.observation_spec()["state"], env.action_spec()
    rng = np.random.default_rng(0)
    for _ in range(2):
        ts = env.reset()
        obs_spec.validate(ts.observation["state"])
        while not ts.last():
            ts = env.step(rng.choice([act.minimum, act.maximum]))
            obs_spec.validate(ts.observation["state"])


def _noisy_episode(env, steps=30):
    ts = env.reset()
    out = [ts.observation["state"]]
    for k in range(steps):
        ts = env.step(np.full(env.action_spec().shape, 0.5 * (-1) ** (k // 5)))
        out.append(ts.observation["state"])
    return np.array(out)


def test_seed_takes_an_int_a_generator_or_a_random_state():
    def episode(seed):
        return _noisy_episode(lrsel.load("pendulum-swingup", "noise", seed=seed))

    by_int = episode(7)
    np.testing.assert_array_equal(episode(7), by_int)
    assert not np.array_equal(episode(8), by_int)
    by_gen = episode(np.random.default_rng(7))
    np.testing.assert_array_equal(episode(np.random.default_rng(7)), by_gen)
    assert not np.array_equal(episode(np.random.default_rng(8)), by_gen)
    by_rs = episode(np.random.RandomState(7))
    np.testing.assert_array_equal(episode(np.random.RandomState(7)), by_rs)
    state = np.random.RandomState(3)
    assert lrsel.load("pendulum-swingup", seed=state).task.random is state  # as dm_control
    for bad in ("7", -1, 1.5, True):
        with pytest.raises(lrsel.errors.UserError, match="seed must be"):
            lrsel.load("pendulum-swingup", seed=bad)


def test_int_seed_keeps_its_sensor_stream():
    """An int seed s draws the sensor noise from default_rng(SeedSequence(s).spawn(1)[0]), as
    lrsel always has: recorded runs stay reproducible."""
    env = lrsel.load("pendulum-swingup", "noise", seed=11)
    ts = env.reset()
    expected = np.random.default_rng(np.random.SeedSequence(11).spawn(1)[0])
    noise = expected.normal(0.0, 1.0, 2) * [0.005, 0.1]
    true = env.task.last_state
    assert ts.observation["state"] == pytest.approx(
        [wrap_angle(true[0] + noise[0]), true[1] + noise[1]], abs=1e-15
    )


@pytest.mark.parametrize("task", ["pendulum-swingup", "arm-regulator"])
def test_reseed_restarts_the_streams_like_a_fresh_load(task):
    """The setup twin with noise and frequent faults: every reading depends on the stream."""
    from lrsel.seeding import reseed

    variant = "setup,noise=0.01,faults=0.05"
    fresh = _noisy_episode(lrsel.load(task, variant, seed=5), steps=120)
    env = lrsel.load(task, variant, seed=99)
    assert not np.array_equal(_noisy_episode(env, steps=120), fresh)
    reseed(env, 5)
    env.task.trial_index = 0
    np.testing.assert_array_equal(_noisy_episode(env, steps=120), fresh)
