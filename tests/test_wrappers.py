"""Wrapped variants behave like environments: auto-reset, pickling, copying, attributes."""

import copy
import pickle

import numpy as np
import pytest

import lrsel
from lrsel.variants import ENV_EFFECTS
from lrsel.wrappers import EnvironmentWrapper

PEND, ARM = "pendulum-swingup", "arm-regulator"

# Every environment (wrapper-based) effect, alone and combined as on the setups; the arm's
# observed-reward safety stop ends trials early, which is an auto-reset of its own.
WRAPPED = [
    (PEND, "delay=2"),
    (PEND, "noise=0.02:0.3"),
    (PEND, "quantisation=2deg"),
    (PEND, "faults=0.05,fault_offset=1.0,fault_length=2"),
    (PEND, "fd_velocity=true"),
    (PEND, "reward_from=observed,noise=0.05"),
    (PEND, "setup"),
    (PEND, "control_period=0.06,delay=1"),
    (ARM, "setup,delay=1"),
    (ARM, "quantisation=5deg,reward_from=observed"),
]


def test_the_list_covers_every_environment_effect():
    named = {kv.split("=")[0] for _, v in WRAPPED for kv in v.split(",") if "=" in kv}
    assert named >= ENV_EFFECTS


def actions(env, k: int) -> np.ndarray:
    """A deterministic, trial-dependent action that swings the system (and, on the arm,
    drives it out of its range so that the safety stop fires)."""
    high = env.action_spec().maximum
    return high * np.sin(0.3 * k + np.arange(len(high)))


def trials(task: str, variant: str, n: int, auto: bool) -> list:
    """``n`` trials; between them either ``reset()`` or ``step()`` after the LAST step (the
    action of that step is ignored by dm_env's rules: a large one must leak nowhere)."""
    env = lrsel.load(task, variant, seed=11)
    out, k = [], 0
    ts = env.reset()
    for trial in range(n):
        if trial:
            ts = env.step(np.full(env.action_spec().shape, 99.0)) if auto else env.reset()
        assert ts.first()
        out.append((ts.observation["state"].copy(), env.task.last_state.copy()))
        while not ts.last():
            k += 1
            ts = env.step(actions(env, k))
            applied = env.physics.data.ctrl.copy()
            out.append(
                (ts.step_type, ts.reward, ts.discount, ts.observation["state"].copy(), applied)
            )
    return out


def same(a: list, b: list) -> bool:
    return len(a) == len(b) and all(
        len(x) == len(y) and all(np.array_equal(u, v) for u, v in zip(x, y, strict=True))
        for x, y in zip(a, b, strict=True)
    )


@pytest.mark.parametrize("task, variant", WRAPPED)
def test_auto_reset_through_step_equals_explicit_reset(task, variant):
    explicit, auto = trials(task, variant, 3, False), trials(task, variant, 3, True)
    assert same(explicit, auto)
    assert isinstance(lrsel.load(task, variant), EnvironmentWrapper)


def test_fd_velocity_starts_every_trial_at_zero_after_an_auto_reset():
    env = lrsel.load(PEND, "fd_velocity=true")
    ts = env.reset()
    while not ts.last():
        ts = env.step([3.0])
    ts = env.step([3.0])  # starts trial 2
    assert ts.first() and ts.observation["state"][1] == 0.0
    assert abs(env.step([0.0]).observation["state"][1]) < 25.0


def test_delay_queue_is_primed_again_after_an_auto_reset():
    env = lrsel.load(PEND, "delay=2")
    ts = env.reset()
    while not ts.last():
        ts = env.step([2.0])
    env.step([3.0])  # the auto-reset step: this action is ignored
    applied = []
    for a in (1.0, -1.0, 0.5):
        env.step([a])
        applied.append(float(env.physics.data.ctrl[0]))
    assert applied == [0.0, 0.0, 1.0]  # two zero actions, then the first chosen one


@pytest.mark.parametrize("clone", ["pickle", "deepcopy"])
@pytest.mark.parametrize("task, variant", [(PEND, "setup"), (ARM, "setup,delay=1,noise=0.01")])
def test_wrapped_variants_pickle_and_copy_and_go_on_bit_for_bit(clone, task, variant):
    env = lrsel.load(task, variant, seed=3)
    env.reset()
    for k in range(7):
        env.step(actions(env, k))
    twin = pickle.loads(pickle.dumps(env)) if clone == "pickle" else copy.deepcopy(env)
    assert type(twin) is type(env) and twin._env is not env._env
    for k in range(7, 150):  # through the end of a trial and an auto-reset on the pendulum
        a, b = env.step(actions(env, k)), twin.step(actions(twin, k))
        assert a.step_type == b.step_type and a.reward == b.reward
        assert np.array_equal(a.observation["state"], b.observation["state"])


def test_attribute_reads_and_writes_reach_the_wrapped_environment():
    env = lrsel.load(PEND, "delay=1,noise=0.01", seed=0)
    inner = env._env._env  # Sensors → DelayedActions → control.Environment
    assert type(inner).__name__ == "Environment"
    env.custom_tag = "run 7"
    assert inner.custom_tag == "run 7" and env.custom_tag == "run 7"
    assert "custom_tag" not in vars(env) and "custom_tag" not in vars(env._env)
    env._step_limit = 5  # dm_control's own attribute: the trial now ends after 5 steps
    ts, steps = env.reset(), 0
    while not ts.last():
        ts, steps = env.step([0.0]), steps + 1
    assert steps == 5
    env.noise = np.array([0.0, 0.0])  # the wrapper's own attribute stays on the wrapper
    assert "noise" in vars(env) and not hasattr(inner, "noise")
    assert env.delay == 1 and env.physics is inner.physics
