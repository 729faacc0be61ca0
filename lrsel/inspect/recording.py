"""``RerunRecorder``: a ``RunObserver`` that streams one repetition to rerun.

Nothing is logged per step: the runner's per-trial buffers are kept until they hold
``SEND_STEPS`` control steps (or ``SEND_SECONDS`` have passed), then sent with one
``send_columns`` per entity, and a file sink is flushed, so memory stays bounded and the
stream costs about 1 ms per trial. Heat maps cost most (one LLR fit per pixel for a policy
map); they are drawn every ``every`` trials or, by default (``every=None``), after the last
trial and whenever one more set keeps the time spent on maps within ``budget`` (3 %) of the
run's wall time. Any error of the stream (a viewer gone, a full disk) becomes one warning
and the run goes on without it. Entity paths are listed in ``lrsel.inspect``.
"""

from __future__ import annotations

import json
import time

import mujoco
import numpy as np
import rerun as rr

from lrsel.experiment import RunObserver, TrialRecord, run_config_record
from lrsel.inspect.bodies import BodyPoses, Shape, body_shapes
from lrsel.inspect.heatmaps import map_plane, policy_map, trajectory_strips, value_map
from lrsel.inspect.layout import blueprint
from lrsel.inspect.sinks import Sink, listening, warn
from lrsel.spec import load_spec

__all__ = ["AUTO_BUDGET", "RerunRecorder"]

SEND_STEPS = 1000  # buffered trials are sent once they hold this many control steps,
SEND_SECONDS = 1.0  # or this long (wall time, s) after the last send
AUTO_BUDGET = 0.03  # share of the run's wall time that heat maps may take by default
GRID_VALUE_PX = (64, 48)  # value map of an RBF (separable grid) critic: one fast product
QUERY_VALUE_PX = (24, 18)  # value map of any other critic (one query per pixel)
POLICY_PX = (20, 15)  # policy map: one greedy action (LLR fit) per pixel
VALUE_COLORMAP, POLICY_COLORMAP = "Viridis", "CyanToYellow"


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
        self.map_trials: list[int] = []  # trials after which heat maps were logged
        self.map_seconds = 0.0  # wall time spent on heat maps
        self._step0 = 0  # the next control step's index on the "step" timeline
        self._pending: list[tuple[int, TrialRecord]] = []  # (first step, trial) not yet sent
        self._sent_at = 0.0
        self._probe: float | None = None  # estimated cost of the first set of maps, s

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
        grid = self._grid_critic = has_value and agent.fast_value_map
        px = GRID_VALUE_PX if grid else QUERY_VALUE_PX
        self.value_plane = map_plane(spec, domain, *px) if has_value else None
        self.policy_plane = (
            map_plane(spec, domain, *POLICY_PX) if policy_map(agent, probe) is not None else None
        )
        label = probe.label
        stamp = time.strftime("%Y%m%d-%H%M%S")
        rid = (
            self.recording_id or f"{config.task}/{config.agent}/seed{config.seed}/rep{rep}/{stamp}"
        )
        rec = self.rec = rr.RecordingStream("lrsel", recording_id=rid)
        layout = blueprint(spec, label, self.value_plane is not None, self.policy_plane is not None)
        if self.sink.kind == "file":
            rec.save(self.sink.target, default_blueprint=layout)
        else:
            rec.connect_grpc(self.sink.target, default_blueprint=layout)
        self._log_static(config, rep, env)

    def _log_static(self, config, rep: int, env) -> None:
        rec, spec = self.rec, self.spec
        text = json.dumps(run_config_record(config, rep), indent=2, default=str)
        doc = f"# {config.task} · {config.agent} · rep {rep}\n\n```json\n{text}\n```\n"
        rec.log("/config", rr.TextDocument(doc, media_type=rr.MediaType.MARKDOWN), static=True)
        for name, unit in zip(spec.state_names, spec.state_units, strict=True):
            rec.log(f"/state/{name}", rr.SeriesLines(names=f"{name} [{unit}]"), static=True)
        for name, unit in zip(spec.action_names, spec.action_units, strict=True):
            for kind, color in (("applied", (31, 119, 180)), ("greedy", (255, 127, 14))):
                style = rr.SeriesLines(names=f"{name} {kind} [{unit}]", colors=[color])
                rec.log(f"/action/{kind}/{name}", style, static=True)
        rec.log("/reward", rr.SeriesLines(names="reward r(k+1)"), static=True)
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
        line = rr.LineStrips2D.from_fields(radii=0.15, colors=[255, 255, 255])
        for _, entity in self._planes():
            rec.log(f"{entity}/trajectory", line, static=True)
        self.poses = BodyPoses(env.physics.model, self.bodies)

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
        if self._maps_due(r.trial, agent):
            t0 = time.perf_counter()
            rec = self.rec
            rec.set_time("step", sequence=self._step0 - 1)
            rec.set_time("sim_time", duration=self._step0 * self.period_ns)
            rec.set_time("trial", sequence=r.trial)
            self._log_maps(r.trial, agent)
            self.map_seconds += time.perf_counter() - t0
            self.map_trials.append(r.trial)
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
        trials = np.repeat([r.trial for r in records], lengths)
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
        for plane, entity in self._planes():
            per_trial = [
                trajectory_strips(plane, np.vstack([r.start_state, r.states]), spec.periodic)
                for r in records
            ]
            strips = [s for trial in per_trial for s in trial]
            columns = rr.LineStrips2D.columns(strips=strips).partition([len(t) for t in per_trial])
            rec.send_columns(f"{entity}/trajectory", last, columns)
        if self.sink.kind == "file":
            rec.flush()
        self._sent_at = time.perf_counter()

    def _planes(self):
        """(plane, entity) of every heat map: the value map and one policy map per action."""
        if self.value_plane is not None:
            yield self.value_plane, "/maps/value"
        if self.policy_plane is not None:
            for name in self.spec.action_names:
                yield self.policy_plane, f"/maps/policy/{name}"

    def _maps_due(self, trial: int, agent) -> bool:
        """Every ``every`` trials; by default after the last trial and whenever one more set
        (and the final one) keeps their total within ``budget`` of the run's wall time."""
        if self.value_plane is None and self.policy_plane is None:
            return False
        if self.every is not None:
            return trial % self.every == 0
        if trial == self.trials - 1:
            return True
        elapsed = time.perf_counter() - self._t0
        return self.map_seconds + 2 * self._map_cost(agent) <= self.budget * elapsed

    def _map_cost(self, agent) -> float:
        """Wall time of one set of maps, s: the mean so far, or before the first set the time
        of 2×2-pixel maps scaled to the full pixel count (an RBF critic's value map, whose cost
        hardly depends on it, is timed at full size)."""
        if self.map_trials:
            return self.map_seconds / len(self.map_trials)
        if self._probe is None:
            self._probe = 0.0
            for plane, draw in ((self.value_plane, value_map), (self.policy_plane, policy_map)):
                if plane is not None:
                    full = draw is value_map and self._grid_critic
                    probe = plane if full else plane.resized(2, 2)
                    t0 = time.perf_counter()
                    draw(agent, probe)
                    scale = 1.0 if full else plane.width * plane.height / 4
                    self._probe += (time.perf_counter() - t0) * scale
        return self._probe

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
            rows.append(("V", "/maps/value/image", VALUE_COLORMAP, plane, lo, hi, V))
            X = agent.stored_samples().get("process model")
            if X is not None and len(X):
                samples = rr.Points2D(plane.to_pixels(X), radii=0.2, colors=[200, 200, 200])
                rec.log("/maps/value/model_samples", samples)
        if self.policy_plane is not None:
            plane = self.policy_plane
            A = policy_map(agent, plane).astype(np.float32)
            for i, name in enumerate(spec.action_names):
                lo, hi = float(spec.action_low[i]), float(spec.action_high[i])
                image = rr.DepthImage(A[:, :, i], colormap=POLICY_COLORMAP, depth_range=(lo, hi))
                rec.log(f"/maps/policy/{name}/image", image)
                unit = spec.action_units[i]
                rows.append((f"greedy {name} [{unit}]", f"/maps/policy/{name}/image",
                             POLICY_COLORMAP, plane, lo, hi, A[:, :, i]))  # fmt: skip
        rec.log(
            "/maps/legend", rr.TextDocument(self._legend(trial, rows), media_type="text/markdown")
        )

    def _legend(self, trial: int, rows: list) -> str:
        plane = rows[0][3]
        (x, y), (ux, uy) = plane.names, plane.units
        lines = [
            f"## Heat maps after trial {trial}, over {plane.label}",
            "",
            f"x: {x} [{ux}] from {plane.low[0]:.3g} (left) to {plane.high[0]:.3g} (right); "
            f"y: {y} [{uy}] from {plane.low[1]:.3g} (bottom) to {plane.high[1]:.3g} (top). "
            f"A state s is drawn at pixel ((s_{x} − x_lo) / (x_hi − x_lo) · W, "
            f"(y_hi − s_{y}) / (y_hi − y_lo) · H). White: the trial's trajectory; "
            "grey: the process model's stored samples.",
            "",
            "| map | entity | pixels W×H | colour map | colour range | min | max |",
            "|---|---|---|---|---|---|---|",
        ]
        for name, entity, cmap, p, lo, hi, values in rows:
            lines.append(
                f"| {name} | `{entity}` | {p.width}×{p.height} | {cmap} | "
                f"{lo:.4g} … {hi:.4g} | {float(values.min()):.4g} | {float(values.max()):.4g} |"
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
