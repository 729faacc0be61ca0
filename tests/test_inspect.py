"""Rerun streaming (lrsel.inspect): recordings read back with rerun's own reader, heat maps,
sinks and the CLI's failure cases."""

import math
import os
import socket
import subprocess
import sys
from collections import defaultdict
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from lrsel.agents import agent_class
from lrsel.cli import main
from lrsel.critics import TdCritic
from lrsel.experiment import RunConfig, RunObserver, run_repetition
from lrsel.features import RbfGrid
from lrsel.features.base import grid_states
from lrsel.inspect.heatmaps import map_plane, trajectory_strips, value_map
from lrsel.spec import load_spec

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

from lrsel.inspect.recording import RerunRecorder  # noqa: E402
from lrsel.inspect.sinks import Sink, parse_sink, prepare_sink  # noqa: E402


def read_rrd(path: Path) -> dict[str, list]:
    """Temporal record batches per entity path (static styling chunks left out)."""
    out = defaultdict(list)
    for chunk in RrdReader(str(path)).stream().to_chunks():
        if not chunk.is_static:
            out[chunk.entity_path].append(chunk.to_record_batch())
    return out


def rows_of(batches: list, column: str, index: str = "step") -> list:
    """All rows of ``column`` over an entity's chunks, sorted by ``index``."""
    pairs = []
    for rb in batches:
        idx = rb.column(index).to_pylist()
        pairs += zip(idx, rb.column(column).to_pylist(), strict=True)
    return [v for _, v in sorted(pairs, key=lambda p: p[0])]


def depth_images(batches: list) -> dict[int, np.ndarray]:
    """trial → the float32 image of a DepthImage entity."""
    out = {}
    for rb in batches:
        for i, trial in enumerate(rb.column("trial").to_pylist()):
            fmt = rb.column("DepthImage:format")[i].values[0].as_py()
            buf = rb.column("DepthImage:buffer")[i].values[0].values.to_numpy()
            out[trial] = buf.view(np.float32).reshape(fmt["height"], fmt["width"])
    return out


class CriticGrid(RunObserver):
    """Remembers the critic's values on the value map's pixel centres after every trial."""

    def __init__(self, recorder: RerunRecorder) -> None:
        self.recorder, self.values = recorder, {}

    def start(self, config, rep, env, agent):
        self.recorder.start(config, rep, env, agent)

    def end_trial(self, record, env, agent):
        plane = self.recorder.value_plane
        self.values[record.trial] = agent.critic.value(plane.states()).reshape(
            plane.height, plane.width
        )
        self.recorder.end_trial(record, env, agent)

    def close(self):
        self.recorder.close()


def config(task: str, agent: str, trials: int, **sets) -> RunConfig:
    params = agent_class(agent).resolve_params(load_spec(task), sets)
    return RunConfig(task, agent, params, trials=trials)


def test_pendulum_recording_reads_back(tmp_path):
    cfg = config("pendulum-swingup", "vgbp-lstd", 4)
    path = tmp_path / "run.rrd"
    recorder = RerunRecorder(Sink("file", str(path)), every=2, recording_id="test")
    grid = CriticGrid(recorder)
    rows = run_repetition(cfg, 0, observer=grid)
    assert recorder.map_trials == [0, 2]
    # recording changes nothing of the run
    assert [r[:6] for r in rows] == [r[:6] for r in run_repetition(cfg, 0)]

    [entry] = RrdReader(str(path)).recordings()
    assert (entry.application_id, entry.recording_id) == ("lrsel", "test")
    data = read_rrd(path)
    for entity in (
        "/state/theta", "/state/omega", "/action/applied/u", "/action/greedy/u", "/reward",
        "/trial/return", "/trial/discounted_return", "/maps/value/image",
        "/maps/value/trajectory", "/maps/value/model_samples", "/maps/policy/u/image",
        "/maps/legend", "/world/pole",
    ):  # fmt: skip
        assert entity in data, entity
    static = {c.entity_path for c in RrdReader(str(path)).stream().to_chunks() if c.is_static}
    assert {"/config", "/world/pole/rod", "/world/pole/bob", "/world/motor_housing"} <= static

    total = sum(r[3] for r in rows)
    steps = rows_of(data["/state/theta"], "step")
    assert steps == list(range(total))
    sim_ns = [rb.column("sim_time").cast("int64").to_numpy() for rb in data["/state/theta"]]
    assert max(map(max, sim_ns)) == total * 30_000_000  # ns, the end of the last step
    assert len(rows_of(data["/world/pole"], "Transform3D:quaternion")) == total
    assert rows_of(data["/trial/return"], "trial", "trial") == [0, 1, 2, 3]
    returns = [v[0] for v in rows_of(data["/trial/return"], "Scalars:scalars", "trial")]
    assert returns == pytest.approx([r[1] for r in rows])

    images = depth_images(data["/maps/value/image"])
    assert sorted(images) == [0, 2]
    for trial, image in images.items():
        np.testing.assert_allclose(image, grid.values[trial], rtol=1e-5, atol=1e-5)
    assert np.ptp(images[2]) > 0


def test_arm_cli_recording(tmp_path):
    """The CLI records the chosen repetition of an arm run: bodies, slice maps, verify."""
    path = tmp_path / "arm.rrd"
    out = tmp_path / "out"
    args = ["run", "arm-regulator", "--agent", "vgbp-llr", "--trials", "2", "--reps", "2"]
    rc = main([*args, "--quiet", "--out", str(out), "--rerun", str(path), "--rerun-rep", "1"])
    assert rc == 0 and path.is_file()
    data = read_rrd(path)
    for entity in ("/world/link1", "/world/link2", "/maps/policy/tau2/image", "/state/dpsi2"):
        assert entity in data, entity
    legend = rows_of(data["/maps/legend"], "TextDocument:text")[0][0]
    assert "(psi1, psi2) at dpsi1 = dpsi2 = 0" in legend
    steps = sum(int(line.split(",")[3]) for line in (out / "rep-001.csv").read_text().split()[1:])
    assert len(rows_of(data["/reward"], "step")) == steps
    rerun_cli = Path(sys.executable).parent / "rerun"
    if rerun_cli.is_file():  # the wheel's own reader agrees the file is valid
        env = {**os.environ, "HOME": str(tmp_path)}
        done = subprocess.run([rerun_cli, "rrd", "verify", path], env=env, capture_output=True)
        assert done.returncode == 0, done.stderr


def test_value_map_of_hand_set_critics():
    spec = load_spec("arm-regulator")
    plane = map_plane(spec, None, 5, 4)
    assert plane.dims == (0, 2) and plane.label == "(psi1, psi2) at dpsi1 = dpsi2 = 0"
    x, y = plane.axes()
    assert x[0] == pytest.approx(-1.2 + 0.24) and y[0] == pytest.approx(1.2 - 0.3)

    class Linear:  # an agent whose V(s) = w·s + 1
        w = np.array([2.0, 5.0, -3.0, 7.0])

        def value_map(self, axes):
            S, shape = grid_states(axes, 4)
            return (S @ self.w + 1.0).reshape(shape)

    expected = 2.0 * x[None, :] - 3.0 * y[:, None] + 1.0
    np.testing.assert_allclose(value_map(Linear(), plane), expected)

    # a hand-set RBF critic: the grid fast path equals its own value() state by state
    rbf = RbfGrid([-1.2, -0.8, -1.2, -0.8], [1.2, 0.8, 1.2, 0.8], [5, 3, 5, 3])
    theta = np.arange(rbf.n_features, dtype=float) - 100.0
    critic = TdCritic(rbf, alpha=0.1, gamma=0.97, lam=0.5, theta0=theta)
    grid = value_map(SimpleNamespace(value_map=critic.value_on_grid), plane)
    np.testing.assert_allclose(grid, critic.value(plane.states()).reshape(4, 5), rtol=1e-12)


def test_trajectory_pixels_and_wrap():
    spec = load_spec("pendulum-swingup")
    plane = map_plane(spec, None, 8, 6)
    x, y = plane.axes()
    centre = np.array([[x[3], y[2]]])
    np.testing.assert_allclose(plane.to_pixels(centre), [[3.5, 2.5]])
    path = np.array([[3.0, 0.0], [3.1, 1.0], [-3.1, 2.0], [-3.0, 3.0]])
    strips = trajectory_strips(plane, path, spec.periodic)
    assert [len(s) for s in strips] == [2, 2]
    assert plane.low == (-math.pi, -25.0) and plane.high == (math.pi, 25.0)


def test_broken_stream_warns_and_run_goes_on(tmp_path, capsys):
    cfg = config("pendulum-swingup", "vgbp-td", 3)
    recorder = RerunRecorder(Sink("file", str(tmp_path / "x.rrd")), every=1)

    class Breaking(RunObserver):
        def start(self, *a):
            recorder.start(*a)
            recorder.rec.send_columns = lambda *a, **k: (_ for _ in ()).throw(OSError("gone"))

        def end_trial(self, *a):
            recorder.end_trial(*a)

        def close(self):
            recorder.close()

    rows = run_repetition(cfg, 0, observer=Breaking())
    assert len(rows) == 3 and recorder.rec is None
    err = capsys.readouterr().err
    assert err.count("warning: rerun recording stopped (OSError: gone)") == 1


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_connect_to_nothing_completes_with_a_warning(tmp_path, capsys):
    port = free_port()
    args = ["run", "pendulum-swingup", "--agent", "vgbp-lstd", "--trials", "2", "--quiet"]
    rc = main([*args, "--out", str(tmp_path / "o"), "--rerun", f"connect=127.0.0.1:{port}"])
    assert rc == 0 and (tmp_path / "o" / "rep-000.csv").is_file()
    err = capsys.readouterr().err
    assert f"warning: no rerun viewer listening at rerun+http://127.0.0.1:{port}/proxy" in err


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--rerun", "spawn"], "--rerun spawn needs a display"),
        (["--rerun", "{tmp}/file.txt/x.rrd"], "is not a folder"),
        (["--rerun", "{tmp}"], "--rerun expects FILE.rrd, spawn or connect"),
        (["--rerun", "connect=nohost"], "expected HOST:PORT"),
        (["--rerun", "x.rrd", "--rerun-rep", "1"], "--rerun-rep must be in 0..0"),
        (["--rerun", "x.rrd", "--rerun-every", "0"], "--rerun-every expects"),
        (["--rerun-every", "3"], "need --rerun"),
    ],
)
def test_cli_rerun_errors_before_the_run(tmp_path, capsys, monkeypatch, extra, message):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    (tmp_path / "file.txt").write_text("")
    out = tmp_path / "out"
    extra = [e.replace("{tmp}", str(tmp_path)) for e in extra]
    rc = main(["run", "pendulum-swingup", "--agent", "zero", "--out", str(out), *extra])
    err = capsys.readouterr().err
    assert rc == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_sink_parsing_and_file_check(tmp_path):
    assert parse_sink("connect") == Sink("connect", "rerun+http://127.0.0.1:9876/proxy")
    assert parse_sink("connect=:9000").target == "rerun+http://127.0.0.1:9000/proxy"
    url = "rerun+http://10.0.0.2:9000/proxy"
    assert parse_sink(f"connect={url}").target == url
    sink = parse_sink(str(tmp_path / "sub" / "r.rrd"))
    assert prepare_sink(sink) == sink and not Path(sink.target).exists()


def test_no_rerun_import_without_rerun(tmp_path):
    """Not on the hot path, and not in the main process of a file recording either."""
    code = (
        "import pickle, sys, lrsel.cli, lrsel.inspect, lrsel.inspect.heatmaps\n"
        "from lrsel.experiment import RunConfig, run_repetition\n"
        "from lrsel.inspect.sinks import parse_sink\n"
        "run_repetition(RunConfig('pendulum-swingup', 'zero', {}, trials=1), 0)\n"
        "pickle.dumps(lrsel.cli._rerun_factory(parse_sink(sys.argv[1]), None))\n"
        "assert not any(m.split('.')[0] == 'rerun' for m in sys.modules), 'rerun imported'\n"
    )
    args = [sys.executable, "-c", code, str(tmp_path / "r.rrd")]
    done = subprocess.run(args, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_auto_schedule_draws_the_final_maps(tmp_path):
    cfg = config("pendulum-swingup", "vgbp-td", 3)
    recorder = RerunRecorder(Sink("file", str(tmp_path / "auto.rrd")))
    run_repetition(cfg, 0, observer=recorder)
    assert recorder.map_trials[-1] == 2
    assert sorted(depth_images(read_rrd(tmp_path / "auto.rrd")["/maps/policy/u/image"])) == [
        *recorder.map_trials
    ]


def test_body_geometry_and_poses():
    from lrsel.inspect.bodies import BodyPoses, body_shapes
    from lrsel.loading import load

    model = load("arm-regulator").physics.model.ptr
    shapes = {s.name: s for s in body_shapes(model)}
    assert shapes["link1_geom"].kind == "capsule" and shapes["base"].fixed
    np.testing.assert_allclose(shapes["link1_geom"].size[:2], [0.008, 0.05])
    qpos = np.zeros((2, model.nq))
    qpos[1, model.joint("psi1").qposadr[0]] = 0.5
    pos, quat = BodyPoses(model, ["link1", "link2"])(qpos)
    np.testing.assert_allclose(pos[1, 1], [0.1 * np.cos(0.5), 0.1 * np.sin(0.5), 0.0], atol=1e-12)
    np.testing.assert_allclose(quat[1, 0], [np.cos(0.25), 0, 0, np.sin(0.25)], atol=1e-12)
