"""Rerun streaming (lrsel.inspect): recordings read back with rerun's own reader (data,
blueprint and recording properties), heat maps, the camera, sinks and the CLI's failure
cases."""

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
from lrsel.agents.base import Agent
from lrsel.cli import main
from lrsel.critics import TdCritic
from lrsel.experiment import RunConfig, RunObserver, run_repetition
from lrsel.features import RbfGrid
from lrsel.features.base import grid_states
from lrsel.inspect.heatmaps import map_plane, trajectory_strips, value_map
from lrsel.loading import load
from lrsel.rewards import wrap_angle
from lrsel.spec import load_spec

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

from lrsel.inspect.bodies import reach_box, system_view  # noqa: E402
from lrsel.inspect.layout import map_frame  # noqa: E402
from lrsel.inspect.recording import RerunRecorder  # noqa: E402
from lrsel.inspect.sinks import Sink, parse_sink, prepare_sink  # noqa: E402
from lrsel.inspect.snapshot import missing as viewer_missing  # noqa: E402

INFINITE = 3  # type code of TimeRangeBoundary's "Infinite" variant in rerun's arrow union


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


def static_rows(path: Path) -> dict[str, dict]:
    """Static data per entity path: component column → its first row (as Python values)."""
    out = defaultdict(dict)
    for chunk in RrdReader(str(path)).stream().to_chunks():
        if chunk.is_static:
            rb = chunk.to_record_batch()
            for name in rb.schema.names:
                out[chunk.entity_path][name] = rb.column(name)[0].as_py()
    return out


def blueprint_rows(path: Path) -> dict[str, dict]:
    """The recording's blueprint: entity path → component column → first row (arrow)."""
    reader = RrdReader(str(path))
    [store] = reader.blueprints()
    out = defaultdict(dict)
    for chunk in reader.stream(store=store).to_chunks():
        rb = chunk.to_record_batch()
        for name in rb.schema.names:
            out[chunk.entity_path][name] = rb.column(name)[0]
    return out


def views_by_name(bp: dict) -> dict[str, str]:
    """View display name → its blueprint entity path."""
    return {
        rows["ViewBlueprint:display_name"].values[0].as_py(): path
        for path, rows in bp.items()
        if "ViewBlueprint:display_name" in rows
    }


def depth_images(batches: list) -> dict[int, np.ndarray]:
    """step → the float32 image of a DepthImage entity."""
    out = {}
    for rb in batches:
        for i, step in enumerate(rb.column("step").to_pylist()):
            fmt = rb.column("DepthImage:format")[i].values[0].as_py()
            buf = rb.column("DepthImage:buffer")[i].values[0].values.to_numpy()
            out[step] = buf.view(np.float32).reshape(fmt["height"], fmt["width"])
    return out


def latest_step(batches: list, step: int) -> int | None:
    """The step of an entity's latest row at or before ``step`` (rerun's latest-at)."""
    steps = [t for rb in batches for t in rb.column("step").to_pylist() if t <= step]
    return max(steps, default=None)


class CriticGrid(RunObserver):
    """Remembers the critic's values on the value map's pixel centres before the first and
    after every trial (key -1 and the trial), and the trial records."""

    def __init__(self, recorder: RerunRecorder) -> None:
        self.recorder, self.values, self.records = recorder, {}, []

    def _remember(self, key, agent):
        plane = self.recorder.value_plane
        V = agent.critic.value(plane.states())
        self.values[key] = np.asarray(V).reshape(plane.height, plane.width)

    def start(self, config, rep, env, agent):
        self.recorder.start(config, rep, env, agent)
        self._remember(-1, agent)

    def end_trial(self, record, env, agent):
        self._remember(record.trial, agent)
        self.records.append(record)
        self.recorder.end_trial(record, env, agent)

    def close(self):
        self.recorder.close()


def config(task: str, agent: str, trials: int, **sets) -> RunConfig:
    params = agent_class(agent).resolve_params(load_spec(task), sets)
    return RunConfig(task, agent, params, trials=trials)


@pytest.fixture(scope="module")
def pendulum_run(tmp_path_factory):
    """A 4-trial vgbp-lstd pendulum run recorded with maps every 2 trials."""
    cfg = config("pendulum-swingup", "vgbp-lstd", 4)
    path = tmp_path_factory.mktemp("rrd") / "run.rrd"
    recorder = RerunRecorder(Sink("file", str(path)), every=2, recording_id="test")
    grid = CriticGrid(recorder)
    rows = run_repetition(cfg, 0, observer=grid)
    return SimpleNamespace(cfg=cfg, path=path, recorder=recorder, grid=grid, rows=rows)


def test_pendulum_recording_reads_back(pendulum_run):
    run = pendulum_run
    cfg, path, recorder, grid, rows = run.cfg, run.path, run.recorder, run.grid, run.rows
    # the initial agent, then after the first trial, every 2 trials and the last one
    assert recorder.map_trials == [-1, 0, 2, 3]
    # recording changes nothing of the run
    assert [r[:6] for r in rows] == [r[:6] for r in run_repetition(cfg, 0)]

    [entry] = RrdReader(str(path)).recordings()
    assert (entry.application_id, entry.recording_id) == ("lrsel", "test")
    data = read_rrd(path)
    for entity in (
        "/state/theta", "/state/omega", "/action/applied/u", "/action/greedy/u", "/reward",
        "/trial/return", "/trial/discounted_return", "/maps/value/image",
        "/maps/value/trajectory", "/maps/value/samples/process\\ model", "/maps/policy/u/image",
        "/maps/value/colour_range", "/maps/legend", "/trials", "/world/pole",
    ):  # fmt: skip
        assert entity in data, entity
    static = static_rows(path)
    assert {"/config", "/world/pole/rod", "/world/pole/bob", "/world/motor_housing"} <= set(static)

    total = sum(r[3] for r in rows)
    steps = rows_of(data["/state/theta"], "step")
    assert steps == list(range(total))
    sim_ns = [rb.column("sim_time").cast("int64").to_numpy() for rb in data["/state/theta"]]
    assert max(map(max, sim_ns)) == total * 30_000_000  # ns, the end of the last step
    assert len(rows_of(data["/world/pole"], "Transform3D:quaternion")) == total
    assert rows_of(data["/trial/return"], "trial", "trial") == [1, 2, 3, 4]  # from 1, as the CSV
    returns = [v[0] for v in rows_of(data["/trial/return"], "Scalars:scalars", "trial")]
    assert returns == pytest.approx([r[1] for r in rows])

    # the maps drawn: the initial critic at step 0, then at the drawn trials' last steps
    ends = np.cumsum([r[3] for r in rows]) - 1
    images = depth_images(data["/maps/value/image"])
    assert sorted(images) == [0, ends[0], ends[2], ends[3]]
    np.testing.assert_allclose(images[0], grid.values[-1], atol=1e-6)
    for trial in (0, 2, 3):
        np.testing.assert_allclose(images[ends[trial]], grid.values[trial], rtol=1e-5, atol=1e-5)
    assert np.ptp(images[ends[2]]) > 0

    # the Trials log: one line per trial at its first step
    starts = [0, *(ends[:-1] + 1)]
    assert rows_of(data["/trials"], "step") == starts
    texts = [t[0] for t in rows_of(data["/trials"], "TextLog:text")]
    assert texts[1].startswith(f"trial 2 · return {rows[1][1]:.5g} · {rows[1][3]} steps")


def test_maps_from_the_start_with_the_default_schedule(tmp_path):
    """Value and policy maps and the legend exist at step 0 and, drawn after the first
    trial, at its last step; the final maps follow the last trial."""
    cfg = config("pendulum-swingup", "vgbp-td", 3)
    recorder = RerunRecorder(Sink("file", str(tmp_path / "auto.rrd")))
    rows = run_repetition(cfg, 0, observer=recorder)
    assert recorder.map_trials[:2] == [-1, 0] and recorder.map_trials[-1] == 2
    data = read_rrd(tmp_path / "auto.rrd")
    first_end = rows[0][3] - 1
    for entity in ("/maps/value/image", "/maps/policy/u/image", "/maps/legend"):
        assert latest_step(data[entity], 0) == 0, entity
        assert latest_step(data[entity], first_end) == first_end, entity
    legend = rows_of(data["/maps/legend"], "TextDocument:text")
    assert legend[0][0].startswith("## Maps of the initial agent, over (theta, omega)")
    assert legend[1][0].startswith("## Maps after trial 1")
    policy = depth_images(data["/maps/policy/u/image"])
    assert sorted(policy) == sorted(depth_images(data["/maps/value/image"]))
    assert len(policy) == len(recorder.map_trials)


def test_recording_name_and_blueprint(pendulum_run):
    """The recording's name, and the blueprint: an unbounded learning curve, map views with
    rulers and fixed bounds on the map, samples hidden, the camera on the hinge."""
    static = static_rows(pendulum_run.path)
    name = static["/__properties"]
    assert name["RecordingInfo:name"] == ["pendulum-swingup · vgbp-lstd · rep 0 · seed 0"]

    bp = blueprint_rows(pendulum_run.path)
    views = views_by_name(bp)
    assert {"Learning curve", "Value V", "Policy u", "Bodies", "Trials"} <= set(views)
    view_range = bp[f"{views['Learning curve']}/TimeAxis"]["TimeAxis:view_range"].values
    for end in ("start", "end"):  # the union's type ids (pyarrow's scalars report 0 for nulls)
        assert view_range.field(end).type_codes.to_pylist() == [INFINITE]
    assert bp["/time_panel"]["TimePanelBlueprint:timeline"].values[0].as_py() == "trial"

    plane = pendulum_run.recorder.value_plane
    x0, y0, x1, y1 = plane.scene_box()
    value = views["Value V"]
    rulers = {k: v.values[0].as_py() for k, v in bp[f"{value}/Rulers"].items() if ":" in k}
    assert rulers == {"Rulers:visible": True, "Rulers:name_x": "theta [rad]",
                      "Rulers:name_y": "omega [10 rad/s]"}  # fmt: skip
    bounds = bp[f"{value}/VisualBounds2D"]["VisualBounds2D:range"].values[0].as_py()
    (bx0, bx1), (by0, by1) = bounds["x_range"], bounds["y_range"]
    assert bx0 < x0 < x1 < bx1 and by0 < y0 < y1 < by1
    assert (x1 - x0) / (bx1 - bx0) > 0.6 and (y1 - y0) / (by1 - by0) > 0.6  # the map fills it
    hidden = bp[f"{value}/ViewContents/overrides/maps/value/samples/visualizers"]
    assert hidden["EntityBehavior:visible"].values[0].as_py() is False

    eye = bp[f"{views['Bodies']}/EyeControls3D"]
    camera = system_view(load("pendulum-swingup").physics.model)
    np.testing.assert_allclose(eye["EyeControls3D:position"].values[0].as_py(), camera.position)


def test_trajectories_and_samples_in_ui_units(pendulum_run):
    """Radii in screen points (rerun stores them negative), and the trajectory's points are
    the trial's states in scene units: (wrapped θ, ω / 10)."""
    static = static_rows(pendulum_run.path)
    for entity in ("/maps/value/trajectory", "/maps/policy/u/trajectory"):
        assert static[entity]["LineStrips2D:radii"] == [-1.25]
    data = read_rrd(pendulum_run.path)
    radii = rows_of(data["/maps/value/samples/process\\ model"], "Points2D:radii")
    assert radii and all(r == [-1.0] for r in radii)

    strips = rows_of(data["/maps/value/trajectory"], "LineStrips2D:strips")
    assert len(strips) == 4  # one row per trial
    r = pendulum_run.grid.records[1]
    states = np.vstack([r.start_state, r.states])
    expected = np.stack([wrap_angle(states[:, 0]), states[:, 1] / 10.0], axis=1)
    # the strips split where θ wraps (a jump of more than π); a lone point between two wraps
    # (here the start, θ = -π, next to θ ≈ π) is no line and is left out
    wraps = np.abs(np.diff(expected[:, 0])) > math.pi
    alone = np.r_[True, wraps] & np.r_[wraps, True]
    drawn = np.vstack([np.array(s) for s in strips[1]])
    np.testing.assert_allclose(drawn, expected[~alone], rtol=1e-6, atol=1e-6)
    assert len(strips[1]) == 1 + int(wraps.sum()) - int(alone.sum())


def test_colour_range_labels_match_the_maps(pendulum_run):
    """The values written at the colour bar's ends are the ends of the image's colour range
    (to three significant digits of it): its min and max, or v … v + 1 for a constant map;
    for a policy map the action bounds."""
    data = read_rrd(pendulum_run.path)
    images = depth_images(data["/maps/value/image"])

    def by_step(entity, column):
        return {
            step: value
            for rb in data[entity]
            for step, value in zip(
                rb.column("step").to_pylist(), rb.column(column).to_pylist(), strict=True
            )
        }

    labels = by_step("/maps/value/colour_range", "Points2D:labels")
    ranges = by_step("/maps/value/image", "DepthImage:depth_range")
    assert sorted(labels) == sorted(images) == sorted(ranges)
    for step, image in images.items():
        [(lo, hi)] = ranges[step]
        lo_px, hi_px = float(image.min()), float(image.max())
        if hi_px > lo_px:
            assert (lo, hi) == pytest.approx((lo_px, hi_px), rel=1e-6)
        else:
            assert (lo, hi) == (lo_px, lo_px + 1.0)
        top, bottom = map(float, labels[step])
        assert top == pytest.approx(hi, abs=0.006 * (hi - lo))
        assert bottom == pytest.approx(lo, abs=0.006 * (hi - lo))
    assert static_rows(pendulum_run.path)["/maps/policy/u/colour_range"]["Points2D:labels"] == [
        "3 V",
        "-3 V",
    ]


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


def test_trajectory_scene_units_and_wrap():
    spec = load_spec("pendulum-swingup")
    plane = map_plane(spec, None, 8, 6)
    assert plane.low == (-math.pi, -25.0) and plane.high == (math.pi, 25.0)
    assert plane.y_factor == 10.0 and plane.titles == ("theta [rad]", "omega [10 rad/s]")
    np.testing.assert_allclose(plane.to_scene(np.array([[1.0, 20.0]])), [[1.0, 2.0]])
    path = np.array([[3.0, 0.0], [3.1, 1.0], [-3.1, 2.0], [-3.0, 3.0]])
    strips = trajectory_strips(plane, path, spec.periodic)
    assert [len(s) for s in strips] == [2, 2]
    arm = map_plane(load_spec("arm-regulator"), None, 8, 6)
    assert arm.y_factor == 1.0 and arm.titles == ("psi1 [rad]", "psi2 [rad]")


@pytest.mark.parametrize("task", ["pendulum-swingup", "arm-regulator"])
def test_image_transform_puts_each_pixel_on_its_state(task):
    """The image's Transform3D takes pixel centre (j + ½, i + ½) to the scene point of the
    state the map was evaluated at there, so trajectories (``to_scene``) lie on the map."""
    plane = map_plane(load_spec(task), None, 7, 5)
    frame = map_frame(plane)
    j, i = np.meshgrid(np.arange(7) + 0.5, np.arange(5) + 0.5)
    scene_x = frame.image_translation[0] + frame.image_scale[0] * j
    scene_y = frame.image_translation[1] + frame.image_scale[1] * i
    expected = plane.to_scene(plane.states()).reshape(5, 7, 2)
    np.testing.assert_allclose(scene_x, expected[..., 0], atol=1e-12)
    np.testing.assert_allclose(scene_y, expected[..., 1], atol=1e-12)
    # the colour bar sits right of the map, as high as it, inside the view's bounds
    x0, y0, x1, y1 = plane.scene_box()
    top, bottom = frame.bar_translation[1], frame.bar_translation[1] + 64 * frame.bar_scale[1]
    assert frame.bar_translation[0] > x1 and (top, bottom) == pytest.approx((y1, y0))
    assert frame.x_range[1] > frame.bar_translation[0] + frame.bar_scale[0]
    (_, label_top), (_, label_bottom) = frame.bar_labels
    assert frame.y_range[0] < label_bottom < y0 < y1 < label_top < frame.y_range[1]


@pytest.mark.parametrize(
    "task, side, up",
    [("pendulum-swingup", [0, -1, 0], [0, 0, 1]), ("arm-regulator", [0, 0, 1], [0, 1, 0])],
)
def test_camera_frames_the_whole_system(task, side, up):
    """The pendulum seen along its hinge from the side away from the motor housing, the arm
    from above (the models' own cameras' directions); every corner of every drawn geom's
    box in every pose within the joints' ranges is inside the view cone (rerun's 55°
    vertical field of view; the panel is at least as wide as tall)."""
    import mujoco

    from lrsel.inspect.bodies import body_shapes

    model = load(task).physics.model.ptr
    drawn = [model.geom(s.name).id for s in body_shapes(model)]
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T  # box corners
    camera = system_view(model)
    view = camera.target - camera.position
    distance = np.linalg.norm(view)
    np.testing.assert_allclose(-view / distance, side, atol=1e-9)
    np.testing.assert_allclose(camera.up, up, atol=1e-9)
    data, rng = mujoco.MjData(model), np.random.default_rng(1)
    low, high = reach_box(model)
    assert np.all(low <= camera.target) and np.all(camera.target <= high)
    worst = 0.0
    for _ in range(200):
        for j in range(model.njnt):  # independent of reach_box's own sampling
            lo, hi = model.jnt_range[j] if model.jnt_limited[j] else (-np.pi, np.pi)
            data.qpos[model.jnt_qposadr[j]] = rng.uniform(lo, hi)
        mujoco.mj_kinematics(model, data)
        for g in drawn:
            local = model.geom_aabb[g, :3] + signs * model.geom_aabb[g, 3:]
            corners = data.geom_xpos[g] + local @ data.geom_xmat[g].reshape(3, 3).T
            to_corner = corners - camera.position
            along = to_corner @ view / distance
            across = np.linalg.norm(to_corner - along[:, None] * view / distance, axis=1)
            worst = max(worst, float(np.degrees(np.arctan2(across, along)).max()))
    assert 15.0 < worst < 27.5  # fills much of the view, nothing cut off


class StubAgent(Agent):
    """An agent with nothing but the viewer interface: V(s) = 2θ − 0.1ω + 1, greedy
    u = 0.5θ − 0.05ω, a state domain of its own and two sets of stored samples."""

    name = "stub"
    with_value = True

    def act(self, s):
        self.last_greedy_action = np.zeros(1)
        return np.zeros(1)

    def value_map(self, axes):
        if not self.with_value:
            return None
        S, shape = grid_states(axes, 2)
        return (2.0 * S[:, 0] - 0.1 * S[:, 1] + 1.0).reshape(shape)

    def policy_map(self, axes):
        S, shape = grid_states(axes, 2)
        return (0.5 * S[:, 0] - 0.05 * S[:, 1]).reshape(*shape, 1)

    def state_domain(self):
        return np.array([-2.0, -10.0]), np.array([2.0, 10.0])

    def stored_samples(self):
        return {"process model": np.array([[1.0, 5.0], [-1.0, -5.0]]), "actor": np.zeros((1, 2))}


@pytest.mark.parametrize("with_value", [True, False])
def test_any_agent_shows_up_through_its_viewer_interface(tmp_path, with_value):
    """An agent that is nothing but ``value_map``/``policy_map``/``state_domain``/
    ``stored_samples`` appears in the maps, without attributes the recorder could know."""
    spec = load_spec("pendulum-swingup")
    agent = StubAgent(spec, {}, np.random.default_rng(0))
    agent.with_value = with_value
    path = tmp_path / "stub.rrd"
    cfg = RunConfig("pendulum-swingup", "stub", {}, trials=2)
    run_repetition(cfg, 0, observer=RerunRecorder(Sink("file", str(path))), agent=agent)
    data, views = read_rrd(path), views_by_name(blueprint_rows(path))

    # pixel centres over the agent's own domain, computed here from first principles
    def centres(w, h):
        x = -2.0 + (np.arange(w) + 0.5) * 4.0 / w
        y = 10.0 - (np.arange(h) + 0.5) * 20.0 / h
        return x[None, :], y[:, None]

    policy = depth_images(data["/maps/policy/u/image"])
    x, y = centres(20, 15)
    for image in policy.values():
        np.testing.assert_allclose(image, 0.5 * x - 0.05 * y, atol=1e-6)
    assert "Policy u" in views
    if not with_value:
        assert not any(e.startswith("/maps/value") for e in data) and "Value V" not in views
        return
    x, y = centres(24, 18)  # not a fast_value_map: the coarser query resolution
    for image in depth_images(data["/maps/value/image"]).values():
        np.testing.assert_allclose(image, 2.0 * x - 0.1 * y + 1.0, atol=1e-5)
    model = rows_of(data["/maps/value/samples/process\\ model"], "Points2D:positions")
    np.testing.assert_allclose(model[-1], [[1.0, 0.5], [-1.0, -0.5]])  # (θ, ω / 10)
    assert rows_of(data["/maps/value/samples/actor"], "Points2D:positions")[-1] == [[0.0, 0.0]]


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


def test_body_geometry_and_poses():
    from lrsel.inspect.bodies import BodyPoses, body_shapes

    model = load("arm-regulator").physics.model.ptr
    shapes = {s.name: s for s in body_shapes(model)}
    assert shapes["link1_geom"].kind == "capsule" and shapes["base"].fixed
    np.testing.assert_allclose(shapes["link1_geom"].size[:2], [0.008, 0.05])
    qpos = np.zeros((2, model.nq))
    qpos[1, model.joint("psi1").qposadr[0]] = 0.5
    pos, quat = BodyPoses(model, ["link1", "link2"])(qpos)
    np.testing.assert_allclose(pos[1, 1], [0.1 * np.cos(0.5), 0.1 * np.sin(0.5), 0.0], atol=1e-12)
    np.testing.assert_allclose(quat[1, 0], [np.cos(0.25), 0, 0, np.sin(0.25)], atol=1e-12)


@pytest.mark.slow
@pytest.mark.skipif(
    viewer_missing() is not None,
    reason="rerun's headless viewer cannot run here (no viewer or no Vulkan driver)",
)
def test_the_viewer_itself_shows_every_view(pendulum_run, tmp_path, monkeypatch):
    """rerun's own viewer, headless, opens the recording at its last trial: no view reports
    a problem, and the trajectory is drawn (its colour in the viewer's screenshot)."""
    from io import BytesIO

    from PIL import Image

    from lrsel.inspect.recording import TRAJECTORY_COLOR
    from lrsel.inspect.snapshot import snapshot

    monkeypatch.setenv("HOME", str(tmp_path))  # the viewer writes its settings there
    png, reports = snapshot(pendulum_run.path, size=(1600, 1000))
    assert {"Learning curve", "Value V", "Policy u", "Bodies"} <= set(reports)
    assert all(not problems for problems in reports.values()), reports
    pixels = np.asarray(Image.open(BytesIO(png)).convert("RGB"), dtype=int)
    assert pixels.shape[:2] == (1000, 1600)
    pink = np.abs(pixels - TRAJECTORY_COLOR).max(axis=-1) < 40
    assert pink.sum() > 100  # the trajectory is drawn, a few points wide
