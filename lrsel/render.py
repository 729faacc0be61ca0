"""Pictures of the tasks: offscreen frames from each model's fixed camera, and
``lrsel render TASK [--agent-file F | --agent zero|random] [--variant V] --out clip.mp4|.gif``,
a rollout rendered to a clip that plays in real time.

The camera is the model's first one (``front`` for the pendulum, looking along the hinge
axis; ``top`` for the arm, looking down on its plane). Headless, MuJoCo renders through EGL:
``use_offscreen_gl`` selects it when lrsel had disabled OpenGL for want of a display and
MuJoCo is not imported yet (otherwise set ``MUJOCO_GL=egl`` before importing lrsel).
"""

from __future__ import annotations

import argparse
import math
import os
import pickle
import sys
from pathlib import Path

import numpy as np

from lrsel.errors import UserError

CAMERA = 0  # each model's first camera is its fixed view of the task
_GL_OFF = ("disable", "disabled", "off", "false", "0")
MIN_FRAME_INTERVAL = 0.02  # s; GIF players show shorter frame delays as 0.1 s


def use_offscreen_gl() -> None:
    """Make sure MuJoCo can render: switch lrsel's headless default ``MUJOCO_GL=disable`` to
    EGL while MuJoCo is not imported yet; raise ``UserError`` if rendering stays disabled."""
    import lrsel

    if os.environ.get("MUJOCO_GL", "").lower() not in _GL_OFF:
        return
    if lrsel.GL_DISABLED_BY_LRSEL and "mujoco" not in sys.modules:
        os.environ["MUJOCO_GL"] = "egl"
        return
    raise UserError(
        "rendering is disabled (MUJOCO_GL=disable): set MUJOCO_GL=egl (headless) or glfw "
        "before lrsel or mujoco is imported"
    )


def render_frame(physics, width: int = 480, height: int = 360) -> np.ndarray:
    """The current scene from the model's fixed camera, ``(height, width, 3)`` uint8."""
    return physics.render(height=height, width=width, camera_id=CAMERA)


def frame_stride(control_period: float) -> int:
    """Control steps per frame, so that frames are at least ``MIN_FRAME_INTERVAL`` apart."""
    return max(1, math.ceil(MIN_FRAME_INTERVAL / control_period - 1e-9))


def _caption(frame: np.ndarray, text: str) -> np.ndarray:
    """``frame`` with ``text`` in its top-left corner (Pillow's default font)."""
    from PIL import Image, ImageDraw

    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    draw.rectangle((0, 0, image.width, 18), fill=(255, 255, 255))
    draw.text((6, 3), text, fill=(20, 20, 20))
    return np.asarray(image)


def rollout_frames(env, agent, trials: int, width: int, height: int, progress: bool = True):
    """Yield the captioned frames of ``trials`` trials of ``agent`` on ``env``: the start
    state and every ``frame_stride``-th control step after it."""
    from tqdm import tqdm

    spec = env.task.spec
    period = env.control_timestep()
    stride = frame_stride(period)
    total = trials * spec.steps_per_trial
    bar = tqdm(total=total, unit="step", desc="render", disable=not progress)
    units = dict(zip(spec.action_names, spec.action_units, strict=True))
    try:
        for trial in range(trials):
            ts = env.reset()
            agent.begin_trial(ts.observation["state"])
            ret, k = 0.0, 0
            while True:
                if k % stride == 0 or ts.last():
                    action = ", ".join(
                        f"{n} {a:+.2f} {units[n]}"
                        for n, a in zip(spec.action_names, env.task.applied_action, strict=True)
                    )
                    text = f"trial {trial + 1}  t {k * period:5.2f} s  {action}  return {ret:8.1f}"
                    yield _caption(render_frame(env.physics, width, height), text)
                if ts.last():
                    break
                s = ts.observation["state"]
                a = agent.act(s)
                ts = env.step(a)
                terminal = ts.last() and ts.discount == 0.0
                agent.observe(s, a, ts.reward, ts.observation["state"], terminal)
                ret += ts.reward
                k += 1
                bar.update()
            agent.end_trial()
            bar.update(spec.steps_per_trial - k)
    finally:
        bar.close()


def write_clip(frames, out: Path, interval: float) -> int:
    """Write ``frames`` (an iterable of uint8 images), ``interval`` s apart, to ``out``
    (.gif, whose delays are whole 10 ms, or .mp4) through a temporary file; returns the
    number of frames."""
    import imageio.v2 as imageio

    suffix = out.suffix.lower()
    tmp = out.with_name(f".{out.stem}.tmp{out.suffix}")
    if suffix == ".gif":
        delay_ms = 10 * round(100 * interval)
        writer = imageio.get_writer(tmp, mode="I", duration=delay_ms, loop=0)
    else:
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise UserError(
                "writing .mp4 needs imageio-ffmpeg: pip install 'lrsel[video]' (or use .gif)"
            ) from None
        writer = imageio.get_writer(tmp, fps=1.0 / interval, codec="libx264", macro_block_size=8)
    n = 0
    try:
        with writer:
            for frame in frames:
                writer.append_data(frame)
                n += 1
        tmp.replace(out)
    finally:
        tmp.unlink(missing_ok=True)
    return n


def load_agent_file(path: Path, task: str):
    """A learned agent saved by ``lrsel run --save-agents`` (a pickle: open only files you
    trust), in greedy mode."""
    from lrsel.agents import agent_class

    try:
        blob = pickle.loads(path.read_bytes())
        name, agent_task = blob["agent"], blob["task"]
    except (OSError, pickle.UnpicklingError, EOFError, KeyError, TypeError) as exc:
        raise UserError(f"--agent-file {path}: not an agent file of lrsel ({exc})") from None
    if agent_task != task:
        raise UserError(f"--agent-file {path} holds an agent of {agent_task!r}, not {task!r}")
    agent = agent_class(name).load(path)
    agent.greedy = True
    return agent


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``render`` subcommand on an argparse ``subparsers`` object."""
    p = subparsers.add_parser(
        "render",
        help="render a rollout of an agent to a clip (.mp4 or .gif), headless",
        description="Render trials of a task from its model's fixed camera, in real time. "
        "A learned agent (--agent-file, from 'lrsel run --save-agents') acts greedily.",
    )
    p.add_argument("task", help="task name (see 'lrsel list')")
    who = p.add_mutually_exclusive_group()
    who.add_argument(
        "--agent-file", type=Path, help="a saved agent (RUN/rep-000.agent), acting greedily"
    )
    who.add_argument("--agent", choices=("zero", "random"), help="a baseline policy (default zero)")
    p.add_argument("--variant", default="nominal", help="model/environment variant")
    p.add_argument("--trials", type=int, default=1, help="trials to render (default 1)")
    p.add_argument("--seed", type=int, default=0, help="seed of the env and the random agent")
    p.add_argument("--size", default="480x360", metavar="WxH", help="frame size (default 480x360)")
    p.add_argument("--out", type=Path, required=True, help="clip file, .mp4 or .gif")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_render)
    return p


def _size(text: str) -> tuple[int, int]:
    w, sep, h = text.lower().partition("x")
    if not (sep and w.isdigit() and h.isdigit() and 16 <= int(w) <= 1280 and 16 <= int(h) <= 960):
        raise UserError(f"--size expects WxH within 16x16 .. 1280x960, got {text!r}")
    return int(w), int(h)


def cmd_render(args: argparse.Namespace) -> int:
    """Render ``args.trials`` trials to ``args.out``; prints the clip's path."""
    if args.out.suffix.lower() not in (".mp4", ".gif"):
        raise UserError(f"--out must end in .mp4 or .gif, got {args.out.name!r}")
    if args.trials < 1:
        raise UserError("--trials must be at least 1")
    if not args.out.parent.is_dir():
        raise UserError(f"--out folder {args.out.parent} does not exist")
    width, height = _size(args.size)
    use_offscreen_gl()

    import lrsel
    from lrsel.agents import agent_class
    from lrsel.spec import load_spec

    spec = load_spec(args.task)
    env = lrsel.load(args.task, args.variant, seed=args.seed)
    if args.agent_file is not None:
        agent = load_agent_file(args.agent_file, args.task)
    else:
        cls = agent_class(args.agent or "zero")
        agent = cls(spec, cls.resolve_params(spec), np.random.default_rng(args.seed))
    interval = frame_stride(env.control_timestep()) * env.control_timestep()
    frames = rollout_frames(env, agent, args.trials, width, height, progress=not args.quiet)
    n = write_clip(frames, args.out, interval)
    print(f"{n} frames, {1000 * interval:.0f} ms apart", file=sys.stderr)
    print(args.out)
    return 0
