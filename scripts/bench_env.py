"""Control steps per second of ``env.step`` beside bare ``mujoco.mj_step`` on the same model.

Both loops do the same physics: per control step, n_sub_steps physics steps of the task's
compiled model with a constant control. The ratio is what dm_control and the task
(observation, reward, termination, clipping) cost on top of MuJoCo.

    python scripts/bench_env.py [--steps 3000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

import lrsel


def bench_env(task: str, variant: str, steps: int) -> float:
    env = lrsel.load(task, variant)
    action = np.zeros(env.action_spec().shape)
    env.reset()
    t0 = time.perf_counter()
    for _ in range(steps):
        if env.step(action).last():
            env.reset()
    return steps / (time.perf_counter() - t0)


def bench_mujoco(task: str, variant: str, steps: int) -> float:
    env = lrsel.load(task, variant)
    env.reset()
    m, d = env.physics.model.ptr, env.physics.data.ptr
    n = int(round(env.control_timestep() / m.opt.timestep))
    d.ctrl[:] = 0.0
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(m, d, nstep=n)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="control steps per measurement")
    parser.add_argument("--repeats", type=int, default=3, help="best of this many measurements")
    args = parser.parse_args()
    cases = [
        ("pendulum-swingup", "nominal"),
        ("arm-regulator", "nominal"),
        ("arm-regulator", "ideal"),
    ]
    print(
        f"{'task':<18} {'variant':<8} {'substeps':>8} {'env steps/s':>12}"
        f" {'mj_step steps/s':>16} {'ratio':>6}"
    )
    for task, variant in cases:
        env = lrsel.load(task, variant)
        sub = int(round(env.control_timestep() / env.physics.model.opt.timestep))
        e = max(bench_env(task, variant, args.steps) for _ in range(args.repeats))
        b = max(bench_mujoco(task, variant, args.steps) for _ in range(args.repeats))
        print(f"{task:<18} {variant:<8} {sub:>8} {e:>12.0f} {b:>16.0f} {e / b:>6.2f}")


if __name__ == "__main__":
    main()
