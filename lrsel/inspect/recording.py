"""``RerunRecorder``: a ``RunObserver`` that streams one repetition to rerun.

Nothing is logged per step: the runner's per-trial buffers are kept until they hold
``SEND_STEPS`` control steps (or ``SEND_SECONDS`` have passed), then sent with one
``send_columns`` per entity, and a file sink is flushed, so memory stays bounded and the
stream costs about 1 ms per trial. Heat maps cost most (one LLR fit per pixel for a policy
map). They are drawn for the initial agent (at step 0, so every point of the timeline has
maps), after the first and the last trial, and in between every ``every`` trials or, by
default (``every=None``), whenever one more set keeps the time spent on maps within
``budget`` (3 %) of the run's wall time. A trial's trajectory is logged at its first step,
so a replayed trial shows its own path on the maps. Everything an agent shows comes from its
viewer interface (``value_map``, ``policy_map``, ``state_domain``, ``stored_samples``,
``fast_value_map``), so any agent appears without code here. Any error of the stream (a
viewer gone, a full disk) becomes one warning and the run goes on without it. Entity paths
are listed in ``lrsel.inspect``.
"""

from __future__ import annotations

import math
import time

import mujoco
import numpy as np
import rerun as rr

from lrsel.experiment import RunObserver, TrialRecord, run_config_record
from lrsel.inspect.bodies import BodyPoses, Shape, body_shapes, system_view
from lrsel.inspect.heatmaps import MapPlane, map_plane, policy_map, trajectory_strips, value_map
from lrsel.inspect.layout import BAR_ROWS, blueprint, map_frame
from lrsel.inspect.sinks import Sink, listening, warn
from lrsel.records import json_text
from lrsel.spec import load_spec

__all__ = ["AUTO_BUDGET", "RerunRecorder", "recording_name"]

SEND_STEPS = 1000  # buffered trials are sent once they hold this many control steps,
SEND_SECONDS = 1.0  # or this long (wall time, s) after the last send
AUTO_BUDGET = 0.03  # share of the run's wall time that heat maps may take by default
GRID_VALUE_PX = (64, 48)  # value map of an RBF (separable grid) critic: one fast product
QUERY_VALUE_PX = (24, 18)  # value map of any other critic (one query per pixel)
POLICY_PX = (20, 15)  # policy map: one greedy action (LLR fit) per pixel
VALUE_COLORMAP, POLICY_COLORMAP = "Viridis", "CyanToYellow"
TRAJECTORY_COLOR = (255, 40, 120)  # reads on both colour maps and on light and dark themes
TRAJECTORY_WIDTH = rr.Radius.ui_points(1.25)  # radius in screen points, whatever the zoom
SAMPLE_RADIUS = rr.Radius.ui_points(1.0)
LABEL_COLOR = (150, 150, 150)  # the colour range's values, on light and dark themes
SAMPLE_COLORS = ((235, 235, 235), (25, 25, 25), (255, 150, 0), (0, 190, 255))


def _xyzw(wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo (w, x, y, z) quaternions → rerun (x, y, z, w)."""
    return np.asarray(wxyz)[..., [1, 2, 3, 0]]


def _archetype(s: Shape):
    """The rerun archetype of one geom, placed and oriented in its body's frame."""
    kw = dict(quaternions=[_xyzw(s.quat)], colors=[(s.rgba * 255).astype(np.uint8)])
    r, h = float(s.size[0]), float(s.size[1])
    if s.kind in ("sphere", "ellipsoid"):
        half = [r, r, r] if s.kind == "sphere" else s.size
        return rr.Ellipsoids3D(half_sizes=[half], centers=[s.pos], fill_mode="solid", **kw)
    if s.kind == "box":
        return rr.Boxes3D(half_sizes=[s.size], centers=[s.pos], fill_mode="solid", **kw)
    if s.kind == "cylinder":
        return rr.Cylinders3D(lengths=[2 * h], radii=[r], centers=[s.pos], **kw)
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, s.quat)
    start = s.pos - R.reshape(3, 3)[:, 2] * h  # rerun capsules run from 0 to +z·length
    return rr.Capsules3D(lengths=[2 * h], radii=[r], translations=[start], **kw)


def recording_name(config, rep: int) -> str:
    """The name under which the viewer lists a recording, e.g.
    "pendulum-swingup · vgbp-lstd · rep 0 · seed 0" (the variant when not nominal)."""
    variant = "" if config.variant == "nominal" else f" · {config.variant}"
    return f"{config.task}{variant} · {config.agent} · rep {rep} · seed {config.seed}"


def _summary(r: TrialRecord) -> str:
    """One line of the Trials log, e.g. "trial 12 · return -812.3 · 100 steps · success"."""
    trial, ret, _, steps, terminated, success = r.row[:6]
    flags = " · terminated" * bool(terminated) + " · success" * bool(success)
    return f"trial {trial} · return {ret:.5g} · {steps} steps{flags}"


def _fmt(value: float, span: float) -> str:
    """``value`` rounded to three significant digits of ``span``, trailing zeros dropped
    (no "-0", no 1e-20 for a zero)."""
    if abs(value) >= 1e5:
        return f"{value:.3g}"
    digits = min(6, max(0, 2 - math.floor(math.log10(span)))) if span > 0 else 3
    text = f"{round(value, digits) + 0.0:.{digits}f}"
    return text.rstrip("0").rstrip(".") if "." in text else text


def _range(v: np.ndarray) -> tuple[float, float]:
    lo, hi = float(np.min(v)), float(np.max(v))
    return lo, (hi if hi > lo else lo + 1.0)


class RerunRecorder(RunObserver):
    """Stream a repetition to ``sink`` (see the module docstring).

    ``every``: heat maps every that many trials (``None``: within ``budget`` of the wall
    time). ``recording_id`` defaults to task/agent/seed/rep and the start time.
    """

    def __init__(
        self,
        sink: Sink,
        every: int | None = None,
        budget: float = AUTO_BUDGET,
        recording_id: str | None = None,
    ) -> None:
        self.sink, self.every, self.budget = sink, every, budget
        self.recording_id = recording_id
        self.rec: rr.RecordingStream | None = None
        self.map_trials: list[int] = []  # trials after which maps were drawn, -1: before any
        self.map_seconds = 0.0  # wall time spent on heat maps
        self._last_map_seconds = 0.0  # the latest set's, the estimate of the next one's
        self._step0 = 0  # the next control step's index on the "step" timeline
        self._pending: list[tuple[int, TrialRecord]] = []  # (first step, trial) not yet sent
        self._sent_at = 0.0

    # -- RunObserver --------------------------------------------------------------------
    def start(self, config, rep: int, env, agent) -> None:
        self._guard(self._start, config, rep, env, agent)

    def end_trial(self, record: TrialRecord, env, agent) -> None:
        if self.rec is not None:
            self._guard(self._end_trial, record, agent)

    def close(self) -> None:
        if self.rec is not None:
            self._guard(self._close)
        self.rec = None

    # -- internals ----------------------------------------------------------------------
    def _guard(self, fn, *args) -> None:
        """Run ``fn``; an error of the stream stops the recording with one warning."""
        try:
            fn(*args)
        except Exception as exc:  # noqa: BLE001 - the learning run must go on
            warn(f"rerun recording stopped ({type(exc).__name__}: {exc}); the run goes on")
            rec, self.rec = self.rec, None
            if rec is not None:
                try:
                    rec.disconnect()
                except Exception:  # noqa: BLE001
                    pass

    def _start(self, config, rep: int, env, agent) -> None:
        spec = self.spec = load_spec(config.task)
        self.trials = config.trials
        self.period_ns = np.timedelta64(round(float(env.control_timestep()) * 1e9), "ns")
        self._t0 = self._sent_at = time.perf_counter()
        domain = agent.state_domain()
        probe = map_plane(spec, domain, 2, 2)
        has_value = value_map(agent, probe) is not None
        px = GRID_VALUE_PX if agent.fast_value_map else QUERY_VALUE_PX
        self.value_plane = map_plane(spec, domain, *px) if has_value else None
        self.policy_plane = (
            map_plane(spec, domain, *POLICY_PX) if policy_map(agent, probe) is not None else None
        )
        stamp = time.strftime("%Y%m%d-%H%M%S")
        rid = (
            self.recording_id or f"{config.task}/{config.agent}/seed{config.seed}/rep{rep}/{stamp}"
        )
        rec = self.rec = rr.RecordingStream("lrsel", recording_id=rid)
        camera = system_view(env.physics.model)
        layout = blueprint(spec, self.value_plane, self.policy_plane, camera)
        if self.sink.kind == "file":
            rec.save(self.sink.target, default_blueprint=layout)
        else:
            rec.connect_grpc(self.sink.target, default_blueprint=layout)
        rec.send_recording_name(recording_name(config, rep))
        self._log_static(config, rep, env)
        if self._has_maps:
            self._draw(-1, agent)

    def _log_static(self, config, rep: int, env) -> None:
        rec, spec = self.rec, self.spec
        text = json_text(run_config_record(config, rep))
        doc = f"# {recording_name(config, rep)}\n\n```json\n{text}\n```\n"
        rec.log("/config", rr.TextDocument(doc, media_type=rr.MediaType.MARKDOWN), static=True)
        envelope = {"aggregation_policy": "MinMax"}  # zoomed out (or per trial): the extremes
        for name, unit in zip(spec.state_names, spec.state_units, strict=True):
            style = rr.SeriesLines(names=f"{name} [{unit}]", **envelope)
            rec.log(f"/state/{name}", style, static=True)
        for name, unit in zip(spec.action_names, spec.action_units, strict=True):
            for kind, color in (("applied", (31, 119, 180)), ("greedy", (255, 127, 14))):
                style = rr.SeriesLines(names=f"{name} {kind} [{unit}]", colors=[color], **envelope)
                rec.log(f"/action/{kind}/{name}", style, static=True)
        rec.log("/reward", rr.SeriesLines(names="reward r(k+1)", **envelope), static=True)
        rec.log("/trial/return", rr.SeriesLines(names="return", widths=2.0), static=True)
        rec.log("/trial/discounted_return", rr.SeriesLines(names="discounted return"), static=True)
        rec.log("/trial/steps", rr.SeriesLines(names="steps"), static=True)
        rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        shapes = body_shapes(env.physics.model)
        part = rr.escape_entity_path_part  # MJCF names may hold "/" or spaces
        for s in shapes:
            path = f"/world/{part(s.name)}" if s.fixed else f"/world/{part(s.body)}/{part(s.name)}"
            rec.log(path, _archetype(s), static=True)
        self.bodies = list(dict.fromkeys(s.body for s in shapes if not s.fixed))
        self.body_paths = [f"/world/{part(b)}" for b in self.bodies]
        line = rr.LineStrips2D.from_fields(radii=TRAJECTORY_WIDTH, colors=[TRAJECTORY_COLOR])
        for plane, entity, cmap in self._planes():
            self._log_map_frame(plane, entity, cmap)
            rec.log(f"{entity}/trajectory", line, static=True)
        if self.policy_plane is not None:
            for i, name in enumerate(spec.action_names):
                lo, hi = float(spec.action_low[i]), float(spec.action_high[i])
                unit = spec.action_units[i]
                labels = (f"{_fmt(hi, hi - lo)} {unit}", f"{_fmt(lo, hi - lo)} {unit}")
                self._log_range_labels(self.policy_plane, f"/maps/policy/{name}", labels, True)
        self.poses = BodyPoses(env.physics.model, self.bodies)

    def _log_map_frame(self, plane: MapPlane, entity: str, colormap: str) -> None:
        """A map view's static scene: y up, the image's placement, the colour bar."""
        rec, frame = self.rec, map_frame(plane)
        rec.log(entity, rr.ViewCoordinates.RIGHT_HAND_Y_UP, static=True)
        place = rr.Transform3D(translation=frame.image_translation, scale=frame.image_scale)
        rec.log(f"{entity}/image", place, static=True)
        bar = rr.Transform3D(translation=frame.bar_translation, scale=frame.bar_scale)
        gradient = np.linspace(1.0, 0.0, BAR_ROWS, dtype=np.float32)[:, None]
        image = rr.DepthImage(gradient, colormap=colormap, depth_range=(0.0, 1.0))
        rec.log(f"{entity}/colour_bar", bar, image, static=True)

    def _log_range_labels(
        self, plane: MapPlane, entity: str, labels: tuple[str, str], static: bool = False
    ) -> None:
        """The colour range's top and bottom values, written above and below the bar."""
        points = rr.Points2D(
            map_frame(plane).bar_labels, radii=0.0, colors=[LABEL_COLOR], labels=labels,
            show_labels=True,
        )  # fmt: skip
        self.rec.log(f"{entity}/colour_range", points, static=static)

    def _indexes(self, steps: np.ndarray, trials: np.ndarray) -> list:
        return [
            rr.TimeColumn("step", sequence=steps),
            rr.TimeColumn("sim_time", duration=(steps + 1) * self.period_ns),
            rr.TimeColumn("trial", sequence=trials),
        ]

    def _series(self, path: str, idx: list, values: np.ndarray) -> None:
        self.rec.send_columns(path, idx, rr.Scalars.columns(scalars=values))

    def _end_trial(self, r: TrialRecord, agent) -> None:
        T = len(r.rewards)
        if T == 0:
            return
        self._pending.append((self._step0, r))
        self._step0 += T
        if self._maps_due(r.trial):
            self._draw(r.trial, agent)
        pending_steps = self._step0 - self._pending[0][0]
        if pending_steps >= SEND_STEPS or time.perf_counter() - self._sent_at >= SEND_SECONDS:
            self._send()

    def _send(self) -> None:
        """Send the buffered trials: one ``send_columns`` per entity, then flush a file."""
        batch, self._pending = self._pending, []
        if not batch:
            return
        rec, spec = self.rec, self.spec
        records = [r for _, r in batch]
        lengths = [len(r.rewards) for r in records]
        steps = batch[0][0] + np.arange(sum(lengths))
        trials = np.repeat([r.trial + 1 for r in records], lengths)  # numbered from 1
        idx = self._indexes(steps, trials)

        def cat(field: str) -> np.ndarray:
            return np.concatenate([getattr(r, field) for r in records])

        states, actions, greedy = cat("states"), cat("actions"), cat("greedy_actions")
        for i, name in enumerate(spec.state_names):
            self._series(f"/state/{name}", idx, states[:, i])
        has_greedy = bool(np.isfinite(greedy).any())
        for i, name in enumerate(spec.action_names):
            self._series(f"/action/applied/{name}", idx, actions[:, i])
            if has_greedy:
                self._series(f"/action/greedy/{name}", idx, greedy[:, i])
        self._series("/reward", idx, cat("rewards"))
        pos, quat = self.poses(cat("qpos"))
        for b, path in enumerate(self.body_paths):
            columns = rr.Transform3D.columns(translation=pos[:, b], quaternion=_xyzw(quat[:, b]))
            rec.send_columns(path, idx, columns)

        ends = np.cumsum(lengths) - 1
        last = self._indexes(steps[ends], trials[ends])
        rows = np.array([r.row[1:4] for r in records], dtype=float)
        for j, entity in enumerate(("return", "discounted_return", "steps")):
            self._series(f"/trial/{entity}", last, rows[:, j])
        starts = np.concatenate([[0], ends[:-1] + 1])
        first = self._indexes(steps[starts], trials[starts])
        rec.send_columns("/trials", first, rr.TextLog.columns(text=[_summary(r) for r in records]))
        for plane, entity, _ in self._planes():
            per_trial = [
                trajectory_strips(plane, np.vstack([r.start_state, r.states]), spec.periodic)
                for r in records
            ]
            strips = [s for trial in per_trial for s in trial]
            columns = rr.LineStrips2D.columns(strips=strips).partition([len(t) for t in per_trial])
            rec.send_columns(f"{entity}/trajectory", first, columns)
        if self.sink.kind == "file":
            rec.flush()
        self._sent_at = time.perf_counter()

    def _planes(self):
        """(plane, entity, colour map) of every heat map: the value map and one policy map
        per action component."""
        if self.value_plane is not None:
            yield self.value_plane, "/maps/value", VALUE_COLORMAP
        if self.policy_plane is not None:
            for name in self.spec.action_names:
                yield self.policy_plane, f"/maps/policy/{name}", POLICY_COLORMAP

    @property
    def _has_maps(self) -> bool:
        return self.value_plane is not None or self.policy_plane is not None

    def _maps_due(self, trial: int) -> bool:
        """After the first and the last trial; between them every ``every`` trials, or by
        default whenever one more set (and the final one) keeps their total within
        ``budget`` of the run's wall time (the latest set's time is the estimate)."""
        if not self._has_maps:
            return False
        if trial in (0, self.trials - 1):
            return True
        if self.every is not None:
            return trial % self.every == 0
        elapsed = time.perf_counter() - self._t0
        return self.map_seconds + 2 * self._last_map_seconds <= self.budget * elapsed

    def _draw(self, trial: int, agent) -> None:
        """Log the maps after ``trial`` (-1: of the initial agent, at step 0) at the
        trial's last step."""
        t0 = time.perf_counter()
        rec = self.rec
        rec.set_time("step", sequence=max(self._step0 - 1, 0))
        rec.set_time("sim_time", duration=self._step0 * self.period_ns)
        rec.set_time("trial", sequence=trial + 1)  # the initial agent's maps: trial 0
        self._log_maps(trial, agent)
        self._last_map_seconds = time.perf_counter() - t0
        self.map_seconds += self._last_map_seconds
        self.map_trials.append(trial)

    def _log_maps(self, trial: int, agent) -> None:
        rec, spec = self.rec, self.spec
        rows = []
        if self.value_plane is not None:
            plane = self.value_plane
            V = value_map(agent, plane).astype(np.float32)
            lo, hi = _range(V)
            rec.log(
                "/maps/value/image",
                rr.DepthImage(V, colormap=VALUE_COLORMAP, depth_range=(lo, hi)),
            )
            self._log_range_labels(plane, "/maps/value", (_fmt(hi, hi - lo), _fmt(lo, hi - lo)))
            rows.append(("V", VALUE_COLORMAP, plane, lo, hi, V))
            for i, (name, X) in enumerate(sorted(agent.stored_samples().items())):
                color = SAMPLE_COLORS[i % len(SAMPLE_COLORS)]
                xy = plane.to_scene(np.asarray(X, dtype=float).reshape(-1, spec.state_dim))
                points = rr.Points2D(xy, radii=SAMPLE_RADIUS, colors=[color])
                rec.log(f"/maps/value/samples/{rr.escape_entity_path_part(name)}", points)
        if self.policy_plane is not None:
            plane = self.policy_plane
            A = policy_map(agent, plane).astype(np.float32)
            for i, name in enumerate(spec.action_names):
                lo, hi = float(spec.action_low[i]), float(spec.action_high[i])
                image = rr.DepthImage(A[:, :, i], colormap=POLICY_COLORMAP, depth_range=(lo, hi))
                rec.log(f"/maps/policy/{name}/image", image)
                unit = spec.action_units[i]
                rows.append((f"{name} [{unit}]", POLICY_COLORMAP, plane, lo, hi, A[:, :, i]))
        rec.log(
            "/maps/legend", rr.TextDocument(self._legend(trial, rows), media_type="text/markdown")
        )

    def _legend(self, trial: int, rows: list) -> str:
        plane = rows[0][2]
        (x, y), (ux, uy) = plane.names, plane.units
        when = "of the initial agent" if trial < 0 else f"after trial {trial + 1}"
        scaled = f" (its ruler in {plane.y_factor:g} {uy})" if plane.y_factor != 1 else ""
        lines = [
            f"## Maps {when}, over {plane.label}",
            "",
            f"x: {x} [{ux}] from {plane.low[0]:.3g} to {plane.high[0]:.3g}; "
            f"y: {y} [{uy}] from {plane.low[1]:.3g} to {plane.high[1]:.3g}{scaled}. "
            "Pink: the trajectory of the trial under the cursor. The agent's stored samples "
            "(`/maps/value/samples`) are hidden; show them with the eye in the blueprint "
            "panel.",
            "",
            "| map | pixels | colour map | colour range | min | max |",
            "|---|---|---|---|---|---|",
        ]
        for name, cmap, p, lo, hi, values in rows:
            lines.append(
                f"| {name} | {p.width}×{p.height} | {cmap} | {lo:.4g} … {hi:.4g} | "
                f"{float(values.min()):.4g} | {float(values.max()):.4g} |"
            )
        return "\n".join(lines) + "\n"

    def _close(self) -> None:
        self._send()
        rec = self.rec
        if self.sink.kind == "file":
            rec.flush()
        else:
            try:
                rec.flush(timeout_sec=2.0)
            except RuntimeError:
                warn(f"the rerun viewer at {self.sink.target} did not take all data in 2 s")
            if not listening(self.sink.target, 0.5):
                warn(f"the rerun viewer at {self.sink.target} went away; later data was dropped")
        rec.disconnect()
