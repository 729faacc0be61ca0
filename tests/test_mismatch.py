"""Model-mismatch effects and the transfer/relearn protocol."""

import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest

import lrsel
from lrsel.agents import agent_class
from lrsel.errors import UserError
from lrsel.experiment import CSV_COLUMNS
from lrsel.loading import compile_model
from lrsel.spec import load_spec
from lrsel.variants import resolve_variant

PEND, ARM = "pendulum-swingup", "arm-regulator"


def model(task, variant="nominal"):
    spec = load_spec(task)
    return compile_model(spec, resolve_variant(spec, variant))


def test_nominal_is_bit_identical_to_the_unperturbed_model():
    for task in (PEND, ARM):
        raw = mujoco.MjModel.from_xml_path(str(load_spec(task).model))
        ours = model(task)
        fields = ("body_mass", "body_inertia", "body_ipos", "dof_armature", "dof_damping",
                  "dof_frictionloss", "actuator_gainprm", "actuator_gear")  # fmt: skip
        for name in fields:
            assert np.array_equal(getattr(raw, name), getattr(ours, name)), (task, name)
        assert raw.opt.timestep == ours.opt.timestep
        env = lrsel.load(task)
        assert type(env).__name__ == "Environment"  # no wrappers on nominal


def test_physical_effects_change_the_compiled_model_as_stated():
    nom, arm = model(ARM), model(ARM, "mass1=1.2,mass2=0.5,friction=2x,backlash=0.03")
    b1, b2 = nom.body("link1").id, nom.body("link2").id
    assert arm.body_mass[b1] == pytest.approx(1.2 * nom.body_mass[b1])
    assert arm.body_mass[b2] == pytest.approx(0.5 * nom.body_mass[b2])
    assert np.allclose(arm.body_inertia[b1], 1.2 * nom.body_inertia[b1])
    assert np.allclose(arm.dof_frictionloss, 2 * nom.dof_frictionloss)
    assert np.allclose(arm.tendon_range, [[-0.03, 0.03], [-0.03, 0.03]])

    added = model(ARM, "friction=0.01,damping=0.02,rotor_inertia=1e-3")
    motors = [nom.joint(j).dofadr[0] for j in ("motor1", "motor2")]
    links = [nom.joint(j).dofadr[0] for j in ("psi1", "psi2")]
    assert np.allclose(added.dof_frictionloss[motors], nom.dof_frictionloss[motors] + 0.01)
    assert np.allclose(added.dof_frictionloss[links], nom.dof_frictionloss[links])
    assert np.allclose(added.dof_damping[motors], nom.dof_damping[motors] + 0.02)
    assert np.allclose(added.dof_armature[motors], nom.dof_armature[motors] + 1e-3)

    longer = model(ARM, "length1=1.5")
    assert longer.body_pos[b2][0] == pytest.approx(0.15)  # the elbow moved out
    assert longer.body_ipos[b1][0] == pytest.approx(0.06)
    assert longer.body_inertia[b1][2] == pytest.approx(2.25 * nom.body_inertia[b1][2])

    p_nom, p = model(PEND), model(PEND, "motor_K=0.9,motor_R=1.1,gain=2,mass=1.2,length=1.1")
    assert p.actuator_gainprm[0, :2] == pytest.approx([9.5 * 1.1, 0.0536 * 0.9])
    assert p.actuator_gear[0, 0] == 2.0
    pole = p_nom.body("pole").id
    assert p.body_mass[pole] == pytest.approx(1.2 * 0.055)
    assert p.body_ipos[pole][2] == pytest.approx(1.1 * 0.042)


def test_pendulum_friction_holds_a_small_torque():
    env = lrsel.load(PEND, "friction=0.005")
    env.reset()
    env.physics.set_task_state([0.0, 0.0])  # upright: gravity torque 0, the motor pushes 0.5 V
    for _ in range(20):
        env.step([0.5])  # 2.8e-3 N m < 5e-3 N m friction
    assert abs(env.physics.task_state()[0]) < 1e-3


def test_delay_applies_the_action_chosen_d_steps_earlier():
    env = lrsel.load(PEND, "delay=2")
    env.reset()
    chosen = [1.0, -2.0, 3.0, 0.5, -1.5]
    applied = []
    for a in chosen:
        env.step([a])
        applied.append(float(env.physics.data.ctrl[0]))
    assert applied == [0.0, 0.0] + chosen[:3]


def measured_trial(variant, seed, steps=60):
    env = lrsel.load(ARM, variant, seed=seed)
    ts = env.reset()
    obs, true = [ts.observation["state"]], [env.task.last_state.copy()]
    for k in range(steps):
        ts = env.step([0.05 * math.sin(k / 5), -0.05])
        obs.append(ts.observation["state"])
        true.append(env.task.last_state.copy())
        if ts.last():
            break
    return np.array(obs), np.array(true)


def test_quantisation_noise_and_faults_are_as_specified_and_seeded():
    obs, true = measured_trial("quantisation=1deg", seed=0)
    q = math.radians(1)
    assert np.allclose(obs[:, [0, 2]] / q, np.round(obs[:, [0, 2]] / q))
    assert np.abs(obs[:, [0, 2]] - true[:, [0, 2]]).max() <= q / 2 + 1e-12
    assert np.array_equal(obs[:, [1, 3]], true[:, [1, 3]])  # velocities untouched

    obs, true = measured_trial("noise=0.01", seed=1, steps=200)
    err = (obs - true)[1:]
    assert 0.008 < err.std() < 0.012 and abs(err.mean()) < 0.002

    a, t = measured_trial("faults=0.05,fault_offset=1.2,fault_length=3", seed=5, steps=200)
    b, _ = measured_trial("faults=0.05,fault_offset=1.2,fault_length=3", seed=5, steps=200)
    c, _ = measured_trial("faults=0.05,fault_offset=1.2,fault_length=3", seed=6, steps=200)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    jump = np.abs(a - t)[:, [0, 2]]
    faulty = jump > 1.0
    assert faulty.any() and np.allclose(jump[faulty], 1.2)
    assert np.all((jump < 1e-12) | faulty)
    runs = np.diff(np.flatnonzero(np.diff(np.r_[0, faulty[:, 0].astype(int), 0])))[::2]
    assert len(runs) and np.all(runs % 3 == 0)  # each fault lasts three samples (may chain)


def test_finite_difference_velocity():
    env = lrsel.load(PEND, "fd_velocity=true")
    ts = env.reset()
    assert ts.observation["state"][1] == 0.0
    prev = ts.observation["state"][0]
    for _ in range(10):
        ts = env.step([3.0])
        theta = ts.observation["state"][0]
        dtheta = (theta - prev + np.pi) % (2 * np.pi) - np.pi
        assert ts.observation["state"][1] == pytest.approx(dtheta / 0.03)
        prev = theta


def test_reward_from_observed_state():
    spec = load_spec(ARM)
    true_env = lrsel.load(ARM, "quantisation=5deg", seed=0)
    obs_env = lrsel.load(ARM, "quantisation=5deg,reward_from=observed", seed=0)
    for env in (true_env, obs_env):
        env.reset()
    r_true, r_obs = true_env.step([0.05, 0.0]), obs_env.step([0.05, 0.0])
    x = r_obs.observation["state"]
    expected = -(x * x) @ spec.reward_Q - 0.05**2 * 2
    assert r_obs.reward == pytest.approx(expected)
    assert r_true.reward != pytest.approx(expected)


def test_bad_variant_strings():
    spec = load_spec(ARM)
    with pytest.raises(UserError, match="accepted: backlash, control_period"):
        resolve_variant(spec, "frobnicate=3")
    with pytest.raises(UserError, match="friction needs a number"):
        resolve_variant(spec, "friction=lots")
    with pytest.raises(UserError, match="does not apply"):
        resolve_variant(spec, "motor_K=0.9")
    with pytest.raises(UserError, match="probability"):
        resolve_variant(spec, "faults=2")
    out = subprocess.run(
        [sys.executable, "-m", "lrsel.cli", "run", ARM, "--agent", "zero", "--variant", "delay=x"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1
    assert "delay needs a number" in out.stderr


def test_setup_variants_exist_with_descriptions():
    for task in (PEND, ARM):
        spec = load_spec(task)
        assert "setup" in spec.variants and spec.variants["setup"].description
        lrsel.load(task, "setup", seed=0).reset()


def test_transfer_evaluation_does_not_change_the_agent(tmp_path):
    from lrsel.experiment import RunConfig, run_repetition
    from lrsel.jobs import Job, execute
    from lrsel.runs import Run

    spec = load_spec(PEND)
    params = agent_class("vgbp-lstd").resolve_params(spec)
    agent = agent_class("vgbp-lstd")(spec, params, np.random.default_rng(0))
    train = RunConfig(PEND, "vgbp-lstd", params, trials=3)
    run_repetition(train, 0, agent=agent)
    agent.save(tmp_path / "a.agent")
    before = (tmp_path / "a.agent").read_bytes()
    theta = agent.critic.theta.copy()
    ev = RunConfig(PEND, "vgbp-lstd", params, "setup", trials=2, seed=4)
    trained = Run(train, tmp_path / "train", "learn-save-agent")
    job = Job(Run(ev, tmp_path / "eval", "evaluate", trained), 0)
    r1, r2 = execute(job, before).rows, execute(job, before).rows
    wall = CSV_COLUMNS.index("wall_s")
    assert [r[:wall] for r in r1] == [r[:wall] for r in r2]  # greedy, same seed: the same
    assert (tmp_path / "a.agent").read_bytes() == before
    loaded = agent_class("vgbp-lstd").load(tmp_path / "a.agent")
    loaded.greedy = True
    rows = run_repetition(ev, 0, agent=loaded)
    assert [r[:wall] for r in rows] == [r[:wall] for r in r1]
    assert np.array_equal(loaded.critic.theta, theta)
    assert len(loaded.model) == len(agent.model)


def test_mismatch_protocol_end_to_end(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "lrsel.cli", "mismatch", PEND, "--agent", "zero,random",
         "--reps", "2", "--trials", "2", "--eval", "setup", "--scan", "friction=0,0.002",
         "--eval-trials", "1", "--workers", "2", "--out", str(tmp_path / "m"), "--quiet"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    import csv

    rows = list(csv.DictReader(open(tmp_path / "m" / "mismatch.csv")))
    assert {(r["agent"], r["variant"]) for r in rows} == {
        (a, v)
        for a in ("zero", "random")
        for v in ("nominal", "setup", "friction=0", "friction=0.002")
    }
    zero = {r["variant"]: r for r in rows if r["agent"] == "zero"}
    assert float(zero["nominal"]["transfer_mean"]) == pytest.approx(-100 * 5 * np.pi**2)
    assert float(zero["friction=0"]["transfer_ratio"]) == pytest.approx(1.0)
    assert zero["setup"]["relearn_final"] != "" and zero["friction=0.002"]["relearn_final"] == ""
    assert (tmp_path / "m" / "scan_friction.png").is_file()
    assert "| zero | `setup` |" in (tmp_path / "m" / "mismatch.md").read_text()
