"""``lrsel run --save-agents`` keeps the final agents; ``lrsel render`` turns a rollout into
a clip, headless."""

import os
import subprocess
import sys

import imageio.v2 as imageio
import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from lrsel.agents import agent_class
from lrsel.cli import main
from lrsel.experiment import RunConfig, RunObserver, run_repetition
from lrsel.render import frame_stride, load_agent_file
from lrsel.spec import load_spec


class _KeepAgent(RunObserver):
    def start(self, config, rep, env, agent) -> None:
        self.agent = agent


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "run"
    args = ["run", "pendulum-swingup", "--agent", "vgbp-lstd", "--trials", "3", "--reps", "2"]
    assert main([*args, "--save-agents", "--workers", "1", "--quiet", "--out", str(out)]) == 0
    return out


def test_save_agents_keeps_each_repetitions_final_agent(saved_run):
    """The saved agent of repetition r acts greedily as the agent at the end of the same
    repetition run again in this process (with single-threaded BLAS, as in the workers)."""
    assert sorted(p.name for p in saved_run.glob("*.agent")) == ["rep-000.agent", "rep-001.agent"]
    spec = load_spec("pendulum-swingup")
    params = agent_class("vgbp-lstd").resolve_params(spec)
    config = RunConfig("pendulum-swingup", "vgbp-lstd", params, trials=3, reps=2)
    states = np.random.default_rng(0).uniform([-np.pi, -10], [np.pi, 10], (20, 2))
    actions = {}
    for rep in (0, 1):
        keep = _KeepAgent()
        with threadpool_limits(1):
            run_repetition(config, rep, observer=keep)
        keep.agent.greedy = True
        saved = load_agent_file(saved_run / f"rep-{rep:03d}.agent", spec.name)
        assert saved.greedy
        actions[rep] = np.array([saved.act(s) for s in states])
        np.testing.assert_array_equal(actions[rep], [keep.agent.act(s) for s in states])
    assert not np.array_equal(actions[0], actions[1])  # two different learners


def _render(*args, cwd):
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY")}
    return subprocess.run(
        [sys.executable, "-m", "lrsel.cli", "render", *map(str, args), "--quiet"],
        cwd=cwd, env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip


def test_render_a_learned_agent_to_gif_and_a_baseline_to_mp4(saved_run, tmp_path):
    """Headless without MUJOCO_GL set: the command selects EGL itself. One frame per
    control step (plus the start), played in real time."""
    gif = tmp_path / "clip.gif"
    agent = saved_run / "rep-000.agent"
    proc = _render("pendulum-swingup", "--agent-file", agent, "--out", gif, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == str(gif)
    frames = imageio.mimread(gif)
    assert len(frames) == 101 and frames[0].shape[:2] == (360, 480)
    assert imageio.get_reader(gif).get_meta_data()["duration"] == 30  # ms, the control period
    assert np.abs(frames[50][20:].astype(int) - frames[0][20:]).max() > 100  # it swung

    mp4 = tmp_path / "arm.mp4"
    proc = _render("arm-regulator", "--agent", "zero", "--size", "320x240", "--out", mp4,
                   cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    reader = imageio.get_reader(mp4)
    assert reader.get_meta_data()["fps"] == pytest.approx(20.0)
    assert reader.count_frames() == 201
    assert reader.get_data(0).shape == (240, 320, 3)


def test_render_rejects_bad_input_in_one_line(saved_run, tmp_path):
    agent = saved_run / "rep-000.agent"
    for args, message in [
        (["pendulum-swingup", "--out", tmp_path / "clip.avi"], "must end in .mp4 or .gif"),
        (["arm-regulator", "--agent-file", agent, "--out", tmp_path / "a.gif"], "not 'arm-"),
        (["pendulum-swingup", "--agent-file", tmp_path, "--out", tmp_path / "a.gif"], "agent"),
        (["pendulum-swingup", "--size", "10x10", "--out", tmp_path / "a.gif"], "--size"),
    ]:
        proc = _render(*args, cwd=tmp_path)
        assert proc.returncode == 2 and message in proc.stderr, proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1
    assert not list(tmp_path.glob("*.gif")) and not list(tmp_path.glob(".*"))


def test_frame_stride_keeps_frames_at_least_20_ms_apart():
    assert [frame_stride(p) for p in (0.05, 0.03, 0.02, 0.01, 0.001)] == [1, 1, 1, 2, 20]
