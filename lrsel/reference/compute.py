"""Compute, cache and read the optimal-control references of a (task, variant).

Per start and per objective (undiscounted trial return, γ-discounted return): box-constrained
iLQR from several heuristic seeds on the MuJoCo control step; the best result is stored as a
feedback policy and its returns are measured on the dm_control env itself. The pendulum is
cross-checked by value iteration; the baselines are the zero and uniformly random policies.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

import mujoco
import numpy as np

import lrsel.reference.baselines as baselines
import lrsel.reference.store as store
from lrsel.domains import domain_of
from lrsel.reference.dynamics import ControlStep
from lrsel.reference.ilqr import ilqr
from lrsel.reference.policy import FeedbackPolicy, physics_state, run_trial
from lrsel.reference.problem import TrialProblem
from lrsel.reference.value_iteration import PendulumGrid

METHOD_VERSION = 2  # bump when the method changes; cached records of other versions are stale
OBJECTIVES = {"undiscounted": "return", "discounted": "discounted_return"}


# Task-spec entries that cannot change the optimum: prose, the other variants (only the
# one in question counts) and agent tables.
NOT_FINGERPRINTED = ("description", "source", "variants", "agent_defaults", "path")


def fingerprint(task: str, variant: str) -> str:
    """sha256 of what the reference depends on: the physics of the variant's MJCF (its
    visual elements discarded, ``lrsel.loading.physics_xml``), the task spec without
    ``NOT_FINGERPRINTED``, the variant's environment options and ``METHOD_VERSION``."""
    from lrsel.loading import model_spec, physics_xml
    from lrsel.spec import load_spec
    from lrsel.variants import resolve_variant

    spec = load_spec(task)
    resolved = resolve_variant(spec, variant)
    task_dict = {k: v for k, v in spec.to_dict().items() if k not in NOT_FINGERPRINTED}
    text = physics_xml(model_spec(spec, resolved))
    text += json.dumps(task_dict, sort_keys=True, default=str)
    text += f"|{variant}|{resolved.env_options}|{METHOD_VERSION}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def task_problems(env, gamma: float) -> list[TrialProblem]:
    """One ``TrialProblem`` per start of the env's task, on its own MuJoCo model."""
    spec = env.task.spec
    m = env.physics.model.ptr
    n_sub = int(round(env.control_timestep() / m.opt.timestep))
    task_index = _task_index(env)
    periodic_x = np.zeros(m.nq + m.nv, dtype=bool)
    periodic_x[task_index[spec.periodic]] = True
    f = ControlStep(m, n_sub, task_index, periodic_x)
    problems = []
    for s0 in spec.initial_states:
        env.physics.set_task_state(s0)
        problems.append(
            TrialProblem(
                f,
                physics_state(env),
                spec.steps_per_trial,
                env.task.reward_function,
                gamma,
                spec.action_low,
                spec.action_high,
            )
        )
    return problems


def _task_index(env) -> np.ndarray:
    """Indices of the task state within [qpos, qvel], found by probing ``physics.task_state()``."""
    m = env.physics.model.ptr
    nx = m.nq + m.nv
    d = env.physics.data
    saved = physics_state(env)
    index = []
    for i in range(nx):
        x = np.zeros(nx)
        x[i] = 0.125
        d.qpos[:], d.qvel[:] = x[: m.nq], x[m.nq :]
        hits = np.flatnonzero(env.physics.task_state() == 0.125)
        index.extend((int(h), i) for h in hits)
    d.qpos[:], d.qvel[:] = saved[: m.nq], saved[m.nq :]
    return np.array([i for _, i in sorted(index)])


def optimise_start(problem: TrialProblem, seeds: dict, **ilqr_options) -> tuple:
    """iLQR from every seed (name → (seed return, U0)); returns the best result and a
    summary per seed."""
    best, runs = None, {}
    for name, (seed_return, U0) in seeds.items():
        t0 = time.perf_counter()
        res = ilqr(problem, U0, **ilqr_options)
        runs[name] = {
            "seed_return": seed_return,
            "optimised_return": -res.cost,
            "seconds": round(time.perf_counter() - t0, 2),
            **res.summary(),
        }
        if best is None or res.cost < best.cost:
            best = res
    return best, runs


def _mirror_of(starts: np.ndarray, i: int) -> int | None:
    """The earlier start that is the reflection −s of start i, if any."""
    for j in range(i):
        if np.allclose(starts[j], -starts[i]):
            return j
    return None


def compute_reference(task: str, variant: str = "nominal", vi_grid: PendulumGrid | None = None):
    """The full reference record of (task, variant) (see ``docs/results/references.md``)."""
    import lrsel

    env = lrsel.load(task, variant)
    spec = env.task.spec
    recipe = domain_of(spec.domain).reference
    t_start = time.perf_counter()
    record: dict = {
        "task": task,
        "variant": variant,
        "fingerprint": fingerprint(task, variant),
        "method_version": METHOD_VERSION,
        "mujoco_version": mujoco.__version__,
        "lrsel_version": lrsel.__version__,
        "discount": spec.discount,
        "starts": spec.initial_states.tolist(),
        "method": (
            "box-constrained iLQR on the MuJoCo control step (central finite differences, "
            "one-sided at the control bounds), Levenberg-Marquardt regularisation, "
            "backtracking line search on the closed-loop forward pass; the best of several "
            "heuristic seeds per start; stored as the time-varying feedback policy "
            "u = clip(u_bar + K (x - x_bar)) and evaluated on the dm_control env"
        ),
        "objectives": {},
    }
    starts = spec.initial_states
    for objective, gamma in (("undiscounted", 1.0), ("discounted", spec.discount)):
        problems = task_problems(env, gamma)
        per_start, policies, convergence, extra = [], [], [], {}
        for i, problem in enumerate(problems):
            mirror = _mirror_of(starts, i)
            if mirror is not None:
                policy = policies[mirror].mirrored()
                convergence.append({"mirror_of_start": mirror})
            else:
                seeds, seed_record = recipe.seeds(problem)
                extra.update(seed_record)
                best, runs = optimise_start(problem, seeds, **recipe.ilqr)
                convergence.append({"seeds": runs, "best_cost": best.cost})
                policy = FeedbackPolicy(
                    best.X,
                    best.U,
                    best.K,
                    problem.dynamics.periodic_x,
                    spec.action_low,
                    spec.action_high,
                )
            policies.append(policy)
            trial = run_trial(env, policy, i, gamma)
            trial["optimiser_return"] = problem.trial_return(policy.X, policy.U)
            per_start.append(trial)
        if recipe.cross_check is not None:
            extra.update(
                recipe.cross_check(problems[0], per_start[0][OBJECTIVES[objective]], vi_grid)
            )
        record["objectives"][objective] = {
            "gamma": gamma,
            "per_start": per_start,
            "convergence": convergence,
            "policies": [p.to_dict() for p in policies],
            **extra,
        }
    record["zero"] = baselines.zero_trials(env, spec.discount)
    record["random"] = baselines.random_trials(env, spec.discount)
    record["seconds"] = round(time.perf_counter() - t_start, 1)
    record["summary"] = summarise(record)
    return record


def summarise(record: dict) -> dict:
    """The headline numbers: returns per start and their mean over the starts (the arm's
    reference is the mean over its block of four corners)."""
    und = record["objectives"]["undiscounted"]["per_start"]
    dis = record["objectives"]["discounted"]["per_start"]
    per = {
        "optimum_return": [t["return"] for t in und],
        "optimum_discounted_return": [t["discounted_return"] for t in dis],
        "zero_return": [t["return"] for t in record["zero"]],
        "zero_discounted_return": [t["discounted_return"] for t in record["zero"]],
        "random_return": [t["return"] for t in record["random"]],
        "random_discounted_return": [t["discounted_return"] for t in record["random"]],
    }
    out: dict = {key: float(np.mean(v)) for key, v in per.items()}
    out["per_start"] = per
    return out


def current_record(
    task: str, variant: str = "nominal", cache_dir: Path | None = None
) -> tuple[dict, Path] | tuple[None, None]:
    """The first reference record of (task, variant) whose fingerprint is current, and its
    file (``store.candidates``: the user cache, then the shipped ones), else (None, None)."""
    expected = None
    for path in store.candidates(task, variant, cache_dir):
        record = store.read(path)
        if record is None:
            continue
        expected = expected or fingerprint(task, variant)
        if record.get("fingerprint") == expected:
            return record, path
    return None, None


def reference_returns(
    task: str, variant: str = "nominal", cache_dir: Path | None = None, force: bool = False
) -> dict:
    """The reference and baseline returns of (task, variant): ``optimum_return``,
    ``optimum_discounted_return``, ``zero_*``, ``random_*`` (means over the starts) and
    ``per_start`` lists. Read from the user cache or the shipped references, or computed
    (minutes) and saved to ``cache_dir`` (default the user cache) when missing, stale
    (model, spec or method changed) or ``force``d."""
    record, path = (None, None) if force else current_record(task, variant, cache_dir)
    if record is None:
        record = compute_reference(task, variant)
        path = store.save(record, task, variant, cache_dir)
    return {**record["summary"], "task": task, "variant": variant, "cached_in": str(path)}


def cached_reference(task: str, variant: str = "nominal", cache_dir: Path | None = None):
    """The reference summary of (task, variant) from the user cache or the shipped
    references if current, else None (never computes: that takes minutes, see
    ``reference_returns``)."""
    record, _ = current_record(task, variant, cache_dir)
    return None if record is None else record["summary"]


def normalised_score(R, R_zero, R_opt):
    """(R − R_zero) / (R_opt − R_zero): 0 for the zero policy, 1 for the optimum;
    broadcasts over arrays."""
    R, R_zero, R_opt = (np.asarray(v, dtype=float) for v in (R, R_zero, R_opt))
    return (R - R_zero) / (R_opt - R_zero)
