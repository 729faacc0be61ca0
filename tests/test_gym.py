"""The Gymnasium environments (lrsel.gym): Gymnasium's own checker, seeded reproducibility
including the sensor randomness, the arm's start corners, and agreement with lrsel.load."""

import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import lrsel
import lrsel.gym  # noqa: F401  (registers the ids)

IDS = ["lrsel/PendulumSwingup-v0", "lrsel/ArmRegulator-v0"]

_CHECK = r"""
import warnings
warnings.simplefilter("error")  # a warning of the checker fails too
import gymnasium as gym
from gymnasium.utils.env_checker import check_env
import lrsel.gym
for env_id in ["lrsel/PendulumSwingup-v0", "lrsel/ArmRegulator-v0"]:
    for variant in ["nominal", "setup"]:
        env = gym.make(env_id, variant=variant)
        check_env(env.unwrapped)
        print(env_id, variant, "ok")
"""


def test_check_env_passes_on_both_ids_and_their_setup_twins():
    """Gymnasium's ``check_env`` with warnings turned into errors, its render check
    included (headless EGL, in a fresh process)."""
    env = {**os.environ, "MUJOCO_GL": "egl"}
    proc = subprocess.run(
        [sys.executable, "-c", _CHECK], env=env, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count(" ok") == 4


def _episode(env, seed, actions, options=None):
    obs, info = env.reset(seed=seed, options=options)
    observations, rewards, states = [obs], [], [info["state"]]
    for a in actions:
        obs, r, terminated, truncated, info = env.step(a)
        observations.append(obs)
        rewards.append(r)
        states.append(info["state"])
        if terminated or truncated:
            break
    return np.array(observations), np.array(rewards), np.array(states)


VARIANTS = [  # (id, variant, whether every episode's readings depend on the seed)
    ("lrsel/PendulumSwingup-v0", "nominal", False),
    ("lrsel/PendulumSwingup-v0", "noise", True),
    ("lrsel/PendulumSwingup-v0", "faults", False),  # p = 0.002: most episodes have none
    ("lrsel/PendulumSwingup-v0", "faults,faults=0.05", True),
    ("lrsel/PendulumSwingup-v0", "setup,noise=0.01", True),
    ("lrsel/ArmRegulator-v0", "nominal", False),
    ("lrsel/ArmRegulator-v0", "faults,faults=0.05", True),
    ("lrsel/ArmRegulator-v0", "setup,noise=0.01,faults=0.05", True),
]


@pytest.mark.parametrize("env_id, variant, random_readings", VARIANTS)
def test_reset_seed_reproduces_the_episode(env_id, variant, random_readings):
    """reset(seed=7) twice with the same actions: identical observations and rewards, also
    when sensor noise and faults make the readings random (other episodes in between)."""
    env = gym.make(env_id, variant=variant)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (120, env.action_space.shape[0])).astype(np.float32)
    obs1, rew1, _ = _episode(env, 7, actions)
    _episode(env, None, actions[::-1])
    _episode(env, 8, actions)
    obs2, rew2, _ = _episode(env, 7, actions)
    np.testing.assert_array_equal(obs2, obs1)
    np.testing.assert_array_equal(rew2, rew1)
    if random_readings:  # so the check above had something to reproduce
        obs3, _, _ = _episode(env, 8, actions)
        n = min(len(obs1), len(obs3))
        assert not np.array_equal(obs3[:n], obs1[:n])


def test_seeded_episode_is_lrsel_load_with_that_seed():
    """A Gymnasium episode after reset(seed=s) is the first trial of lrsel.load(seed=s),
    with the actions scaled from [-1, 1] to the task's bounds."""
    variant = "setup,noise=0.01,faults=0.05"
    env = gym.make("lrsel/PendulumSwingup-v0", variant=variant)
    actions = np.random.default_rng(1).uniform(-1, 1, (100, 1))
    observations, rewards, _ = _episode(env, 3, actions)
    dm = lrsel.load("pendulum-swingup", variant, seed=3)
    ts = dm.reset()
    np.testing.assert_array_equal(ts.observation["state"], observations[0])
    for k, a in enumerate(actions):
        ts = dm.step(3.0 * a)
        np.testing.assert_array_equal(ts.observation["state"], observations[k + 1])
        assert ts.reward == rewards[k]


def test_arm_start_corner_option_and_the_cycle():
    env = gym.make("lrsel/ArmRegulator-v0")
    corners = lrsel.load("arm-regulator").task.spec.initial_states
    _, info = env.reset(seed=0)
    starts = [info["state"]] + [env.reset()[1]["state"] for _ in range(4)]
    np.testing.assert_array_equal(starts, corners[[0, 1, 2, 3, 0]])  # the documented cycle
    _, info = env.reset(options={"start": 2})
    np.testing.assert_array_equal(info["state"], corners[2])
    np.testing.assert_array_equal(env.reset()[1]["state"], corners[3])  # and on from there
    _, info = env.reset(seed=0)
    np.testing.assert_array_equal(info["state"], corners[0])  # a seed restarts the cycle
    for bad in (4, -1, 1.0, "1"):
        with pytest.raises(ValueError, match="start"):
            env.reset(options={"start": bad})


def test_spaces_actions_and_termination():
    pend = gym.make("lrsel/PendulumSwingup-v0")
    assert isinstance(pend.observation_space, gym.spaces.Box)
    np.testing.assert_array_equal(pend.observation_space.high, [np.pi, 25.0])
    np.testing.assert_array_equal(pend.action_space.high, [1.0])
    pend.reset(seed=0)
    *_, info = pend.step(np.array([0.5], dtype=np.float32))
    assert info["applied_action"] == pytest.approx([1.5])  # 0.5 of the 3 V bound
    physical = gym.make("lrsel/PendulumSwingup-v0", normalize_actions=False)
    np.testing.assert_array_equal(physical.action_space.high, [3.0])

    arm = gym.make("lrsel/ArmRegulator-v0")
    arm.reset(seed=0, options={"start": 0})
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):  # full torque outwards: the arm leaves ±1.2 rad
        _, reward, terminated, truncated, info = arm.step(np.ones(2, dtype=np.float32))
        steps += 1
    assert terminated and not truncated and reward == -4.0e4
    assert np.abs(info["state"][[0, 2]]).max() > 1.2
    pend.reset(seed=0)
    results = [pend.step(np.zeros(1, dtype=np.float32)) for _ in range(100)]
    assert results[-1][3] and not results[-1][2]  # 100 steps: the 3 s limit truncates
    assert not any(r[2] or r[3] for r in results[:-1])
