"""Optimal-control references (lrsel.reference): iLQR on the MuJoCo model, value iteration,
LQR agreement on a linear-quadratic toy, feedback evaluation, cache and CLI."""

from __future__ import annotations

import argparse
import json

import mujoco
import numpy as np
import pytest
from scipy.linalg import solve_discrete_are
from scipy.optimize import minimize

import lrsel
from lrsel.domains.arm import DOMAIN as ARM
from lrsel.domains.pendulum_swings import heuristic_swings
from lrsel.errors import UserError
from lrsel.reference import compute, normalised_score, reference_returns, store
from lrsel.reference.cli import add_parser
from lrsel.reference.compute import optimise_start, task_problems
from lrsel.reference.dynamics import ControlStep
from lrsel.reference.ilqr import box_qp, ilqr
from lrsel.reference.lqr import discounted_lqr
from lrsel.reference.policy import FeedbackPolicy, run_trial
from lrsel.reference.problem import TrialProblem
from lrsel.reference.value_iteration import PendulumGrid, value_iteration
from lrsel.rewards import QuadraticReward, wrap_angle

# A lightly damped spring-mass on a slide joint with the Euler integrator: each physics step (and so
# each control step of 10) is exactly linear in (q, q̇, u); the bounds are never reached.
LQ_XML = """
<mujoco><option timestep="0.01" integrator="Euler" gravity="0 0 0"/>
<worldbody><body><joint name="x" type="slide" axis="1 0 0" stiffness="2" damping="0.1"/>
<inertial pos="0 0 0" mass="0.5" diaginertia="1e-3 1e-3 1e-3"/></body></worldbody>
<actuator><motor joint="x" ctrlrange="-1000 1000"/></actuator></mujoco>
"""


def control_step_matrices(model: mujoco.MjModel, n_sub: int) -> tuple[np.ndarray, np.ndarray]:
    """A, B of n_sub physics steps from MuJoCo's own mjd_transitionFD (products)."""
    d = mujoco.MjData(model)
    nx, nu = 2 * model.nv, model.nu
    A1, B1 = np.zeros((nx, nx)), np.zeros((nx, nu))
    mujoco.mjd_transitionFD(model, d, 1e-6, True, A1, B1, None, None)
    A = np.linalg.matrix_power(A1, n_sub)
    B = sum(np.linalg.matrix_power(A1, i) @ B1 for i in range(n_sub))
    return A, B


@pytest.mark.parametrize("gamma", [1.0, 0.97])
def test_linear_quadratic_toy_equals_dare(gamma):
    """The reference of an LTI problem is the LQR return from solve_discrete_are."""
    model = mujoco.MjModel.from_xml_string(LQ_XML)
    f = ControlStep(model, 10, [0, 1])
    Q, P = np.array([3.0, 0.2]), np.array([0.5])
    reward = QuadraticReward(Q, P, np.zeros(2, dtype=bool))
    x0 = np.array([1.0, -0.5])
    problem = TrialProblem(f, x0, 300, reward, gamma, np.array([-1000.0]), np.array([1000.0]))
    res = ilqr(problem, np.zeros((300, 1)))
    assert res.converged and np.abs(res.U).max() < 100  # no active bounds

    A, B = control_step_matrices(model, 10)
    assert np.abs(np.linalg.eigvals(A)).min() > 0.95  # slow free decay: the gains matter
    Qm, Pm = np.diag(Q), np.diag(P)
    g = np.sqrt(gamma)
    S = solve_discrete_are(g * A, g * B, A.T @ Qm @ A, Pm + B.T @ Qm @ B, s=A.T @ Qm @ B)
    lqr_return = -x0 @ S @ x0
    assert -res.cost == pytest.approx(lqr_return, rel=1e-7)
    S2, K = discounted_lqr(A, B, Qm, Pm, gamma)
    np.testing.assert_allclose(S2, S, rtol=1e-10)
    np.testing.assert_allclose(res.K[0], K, rtol=1e-4)  # first gain = stationary LQR gain


def test_box_qp_matches_bounded_minimiser():
    rng = np.random.default_rng(3)
    for _ in range(20):
        L = rng.normal(size=(2, 2))
        H = L @ L.T + 0.1 * np.eye(2)
        g = rng.normal(size=2) * 3
        lo, hi = -rng.uniform(0, 1, 2), rng.uniform(0, 1, 2)
        v, free = box_qp(H, g, lo, hi)
        ref = minimize(
            lambda z, H=H, g=g: 0.5 * z @ H @ z + g @ z,
            np.zeros(2),
            jac=lambda z, H=H, g=g: H @ z + g,
            bounds=list(zip(lo, hi, strict=True)),
            method="L-BFGS-B",
            tol=1e-12,
        ).x
        np.testing.assert_allclose(v, ref, atol=1e-6)
        assert np.all(free == ((v > lo + 1e-9) & (v < hi - 1e-9)))


def test_control_step_jacobian_is_product_of_physics_steps():
    """On the arm (implicitfast; mjd_transitionFD does not support the pendulum's RK4), while
    both links slide, the control-step Jacobians equal the chain rule over its 50 physics
    steps."""
    env = lrsel.load("arm-regulator")
    m = env.physics.model.ptr
    f = ControlStep(m, 50, [1, 5, 3, 7])
    x = np.array([[0.5, 0.505, -0.3, -0.31, 0.6, 0.6, -0.5, -0.5]])
    u = np.array([[0.08, -0.09]])
    A, B = f.jacobians(x, u)
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], d.ctrl[:] = x[0, :4], x[0, 4:], u[0]
    Ac, Bc = np.eye(8), np.zeros((8, 2))
    for _ in range(50):  # A = Π A_i, B = Σ (Π A_j) B_i along the trajectory
        A1, B1 = np.zeros((8, 8)), np.zeros((8, 2))
        mujoco.mjd_transitionFD(m, d, 1e-6, True, A1, B1, None, None)
        Ac, Bc = A1 @ Ac, A1 @ Bc + B1
        mujoco.mj_step(m, d)
    assert np.abs(A[0]).max() > 1 and np.abs(B[0]).max() > 1
    np.testing.assert_allclose(A[0], Ac, atol=1e-4)
    np.testing.assert_allclose(B[0], Bc, atol=1e-4)


@pytest.fixture(scope="module")
def pendulum():
    """The undiscounted swing-up: heuristics, the optimiser from them, its feedback policy."""
    env = lrsel.load("pendulum-swingup")
    problem = task_problems(env, 1.0)[0]
    swings = heuristic_swings(problem)
    best, runs = optimise_start(problem, {k: (v[0], v[3]) for k, v in swings.items()})
    policy = FeedbackPolicy(
        best.X, best.U, best.K, problem.dynamics.periodic_x, problem.u_low, problem.u_high
    )
    return env, problem, swings, best, policy


def test_swing_up_ends_upright_and_beats_every_heuristic(pendulum):
    env, problem, swings, best, policy = pendulum
    trial = run_trial(env, policy, 0, 1.0)  # on the dm_control env itself
    assert abs(trial["final_state"][0]) < 1e-3 and abs(trial["final_state"][1]) < 1e-2
    assert trial["return"] == pytest.approx(-best.cost, abs=1e-6)
    assert set(swings) == {"bang_bang_1", "bang_bang_2", "energy_pumping"}
    for name, (R, _, X, _) in swings.items():
        assert abs(wrap_angle(X[-1, 0])) < 0.05  # every heuristic does swing up
        assert trial["return"] > R + 1.0, name  # strictly better than the tuned heuristic
    zero = run_trial(env, lambda k, x: np.zeros(1), 0, 1.0)["return"]
    assert zero == pytest.approx(-100 * 5 * np.pi**2)  # hanging still: 5π² per step


def test_feedback_policy_survives_a_kick_that_topples_the_open_loop(pendulum):
    env, _, _, _, policy = pendulum

    def kicked(controller):
        return lambda k, x: controller(k, x) + (1.0 if k == 60 else 0.0)

    open_loop = run_trial(env, kicked(lambda k, x: policy.U[k]), 0, 1.0)
    closed = run_trial(env, kicked(policy), 0, 1.0)
    assert abs(closed["final_state"][0]) < 0.02
    assert abs(open_loop["final_state"][0]) > 0.5
    assert closed["return"] > open_loop["return"] + 100


def test_value_iteration_agrees_with_optimiser(pendulum):
    """Tolerance 1 %: the VI greedy policy (one-step look-ahead on the MuJoCo model) has
    interpolation error from a 121×81 grid (h = 0.052 rad, 0.62 rad/s) and 13 actions
    0.5 V apart; its gap to the optimiser shrinks ≈ linearly with the grid spacing
    (3.6 %, 0.66 %, 0.36 % at 61×41, 121×81, 241×161). Being a feasible policy it must not
    beat a globally optimal iLQR result."""
    _, problem, _, best, _ = pendulum
    vi = value_iteration(problem, PendulumGrid(121, 81, 25.0, 13))
    R_opt = -best.cost
    assert vi.greedy_return <= R_opt + 1e-6
    assert abs(vi.greedy_return - R_opt) < 0.01 * abs(R_opt)
    assert abs(vi.grid_value - R_opt) < 0.03 * abs(R_opt)


def test_arm_is_mirror_symmetric():
    """Reflecting the start and the actions reflects the trajectory (used for corners 3, 4)."""
    env = lrsel.load("arm-regulator")
    U = np.random.default_rng(0).uniform(-0.06, 0.06, (60, 2)) - [0.04, 0.0]
    paths = []
    for start, sign in ((0, 1.0), (3, -1.0)):
        states: list = []

        def controller(k, x, s=sign, states=states):
            states.append(x)
            return s * U[min(k, 59)]

        run_trial(env, controller, start, 1.0)
        paths.append(np.array(states[:60]))
    np.testing.assert_allclose(paths[0], -paths[1], atol=1e-9)


def test_normalised_score_is_vectorised():
    R = np.array([-4934.8, -698.7, -2816.75])
    np.testing.assert_allclose(normalised_score(R, -4934.8, -698.7), [0.0, 1.0, 0.5])
    np.testing.assert_allclose(
        normalised_score([[1.0], [3.0]], [0.0, 1.0], 3.0), [[1 / 3, 0], [1, 1]]
    )


def test_cache_is_written_atomically_and_reused(tmp_path, monkeypatch):
    task, variant = "pendulum-swingup", "nominal"
    summary = {k: -1.0 for k in ("optimum_return", "zero_return")}
    summary["per_start"] = {"optimum_return": [-1.0], "zero_return": [-1.0]}
    record = {"fingerprint": compute.fingerprint(task, variant), "summary": summary}
    path = store.save(record, task, variant, tmp_path)
    assert json.loads(path.read_text()) == record
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporary left over

    calls = []

    def fake_compute(t, v):
        calls.append((t, v))
        return {
            "fingerprint": compute.fingerprint(t, v),
            "summary": {**summary, "zero_return": -2.0},
        }

    monkeypatch.setattr(compute, "compute_reference", fake_compute)
    assert reference_returns(task, variant, tmp_path)["optimum_return"] == -1.0 and not calls
    store.save({**record, "fingerprint": "stale"}, task, variant, tmp_path)
    assert reference_returns(task, variant, tmp_path)["zero_return"] == -2.0 and calls
    assert store.load(task, variant, tmp_path)["summary"]["zero_return"] == -2.0


def test_cli_reference(tmp_path, capsys, monkeypatch):
    parser = argparse.ArgumentParser()
    add_parser(parser.add_subparsers(dest="command"))
    monkeypatch.setattr(
        compute,
        "compute_reference",
        lambda t, v: {
            "fingerprint": compute.fingerprint(t, v),
            "summary": {"optimum_return": -5.0, "per_start": {"optimum_return": [-5.0]}},
        },
    )
    args = parser.parse_args(["reference", "pendulum-swingup", "--out", str(tmp_path)])
    assert args.func(args) == 0
    assert "optimum_return" in capsys.readouterr().out
    with pytest.raises(UserError):
        args = parser.parse_args(["reference", "no-such-task"])
        args.func(args)
    with pytest.raises(UserError):
        args = parser.parse_args(["reference", "pendulum-swingup", "--variant", "nope"])
        args.func(args)


@pytest.mark.slow
def test_arm_corner_reaches_centre():
    """iLQR from the best bang-bang seed on the friction/backlash arm, evaluated on the env."""
    env = lrsel.load("arm-regulator")
    problem = task_problems(env, 1.0)[0]
    seeds, _ = ARM.reference.seeds(problem, keep=1)
    best, runs = optimise_start(problem, seeds, max_iter=25, tol=1e-5, eps=(1e-4, 1e-3))
    policy = FeedbackPolicy(
        best.X, best.U, best.K, problem.dynamics.periodic_x, problem.u_low, problem.u_high
    )
    trial = run_trial(env, policy, 0, 1.0)
    (run,) = runs.values()
    assert trial["return"] > run["seed_return"]  # the best seed is already within 0.1 %
    assert not trial["terminated"] and np.abs(trial["final_state"][0::2]).max() < 0.02
    assert trial["return"] == pytest.approx(-best.cost, rel=1e-6)


@pytest.mark.parametrize("task", lrsel.ALL_TASKS)
def test_shipped_references_are_current_and_replay_their_optimum(task):
    """The nominal references ship with the package, match the current model, task and
    method (else: python scripts/compute_references.py --ship), are what a fresh user cache
    finds, and their stored feedback policies achieve the stored returns on this install."""
    record = store.read(store.shipped_path(task, "nominal"))
    assert record is not None and record["fingerprint"] == compute.fingerprint(task, "nominal")
    assert compute.cached_reference(task) == record["summary"]  # the user cache is empty
    env = lrsel.load(task)
    for objective in ("undiscounted", "discounted"):
        section = record["objectives"][objective]
        for start, (policy, trial) in enumerate(
            zip(section["policies"], section["per_start"], strict=True)
        ):
            replay = run_trial(env, FeedbackPolicy.from_dict(policy), start, section["gamma"])
            assert replay["return"] == pytest.approx(trial["return"], rel=1e-9)
            assert replay["discounted_return"] == pytest.approx(
                trial["discounted_return"], rel=1e-9
            )
    if task == "pendulum-swingup":
        assert round(record["summary"]["optimum_return"], 1) == -698.7


def test_computed_references_go_to_the_user_cache(tmp_path, monkeypatch):
    """A variant's reference is computed once into $XDG_CACHE_HOME/lrsel/references (not
    the working directory), then found there from any folder."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)
    calls = []

    def fake_compute(t, v):
        calls.append((t, v))
        summary = {"optimum_return": -9.0, "per_start": {"optimum_return": [-9.0]}}
        return {"fingerprint": compute.fingerprint(t, v), "summary": summary}

    monkeypatch.setattr(compute, "compute_reference", fake_compute)
    assert compute.cached_reference("pendulum-swingup", "heavier") is None
    ref = reference_returns("pendulum-swingup", "heavier")
    expected = tmp_path / "cache" / "lrsel" / "references" / "pendulum-swingup__heavier.json"
    assert ref["cached_in"] == str(expected) and expected.is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cache"]
    other = tmp_path / "elsewhere"
    other.mkdir()
    monkeypatch.chdir(other)
    assert compute.cached_reference("pendulum-swingup", "heavier")["optimum_return"] == -9.0
    assert reference_returns("pendulum-swingup", "heavier")["optimum_return"] == -9.0
    assert len(calls) == 1
    # The nominal reference is the shipped one: nothing is computed for it.
    assert reference_returns("pendulum-swingup")["cached_in"].endswith(
        "lrsel/reference/data/pendulum-swingup__nominal.json"
    )
    assert len(calls) == 1
