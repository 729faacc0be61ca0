"""Render the README's pictures of the tasks from their models' fixed cameras.

One frame of each task, part-way through the shipped optimal-control reference trial (the
pendulum swinging up, the arm on its way from the first corner to the centre).

    MUJOCO_GL=egl python scripts/render_readme_frames.py [--out docs/images]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lrsel.render import use_offscreen_gl

FRAMES = {"pendulum-swingup": 14, "arm-regulator": 8}  # control step of the frame


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=Path("docs/images"))
    p.add_argument("--size", default="400x300", metavar="WxH")
    args = p.parse_args()
    width, height = (int(v) for v in args.size.split("x"))
    use_offscreen_gl()

    import imageio.v3 as imageio

    import lrsel
    from lrsel.reference.compute import current_record
    from lrsel.reference.policy import FeedbackPolicy, physics_state
    from lrsel.render import render_frame

    args.out.mkdir(parents=True, exist_ok=True)
    for task, step in FRAMES.items():
        record, _ = current_record(task)
        policy = FeedbackPolicy.from_dict(record["objectives"]["undiscounted"]["policies"][0])
        env = lrsel.load(task)
        env.task.trial_index = 0
        env.reset()
        for k in range(step):
            env.step(policy(k, physics_state(env)))
        path = args.out / f"{task}.png"
        imageio.imwrite(path, render_frame(env.physics, width, height))
        print(path, env.physics.task_state().round(3).tolist())


if __name__ == "__main__":
    main()
