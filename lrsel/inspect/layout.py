"""The blueprint sent with every recording: the layout the viewer opens on, and where each
part of a heat-map view sits in its scene.

Three columns: the learning curve (the whole run, however far the cursor is) above the
per-step time series (state, action, reward); the value map above one policy map per
action component; the 3-D bodies, framed by ``bodies.system_view``, above the maps' legend
and the run's configuration, with the Trials log between them (one row per trial at its first step:
clicking one moves the cursor there). The blueprint and selection panels start collapsed,
and so does the time panel to its controls (play, the timeline's name and the time field).

It opens on the ``trial`` timeline, where the learning curve's axis is the trial number and
playing runs through the trials (maps, trajectory, bodies at the trial's end); on ``step``
a trial is replayed step by step. rerun 0.46 plots a time series against the time panel's
timeline only (a view cannot pick its own, rerun issue #6828), so this is the one way to
read the learning curve against trial numbers; on either timeline it spans the whole run.

A map view (origin ``/maps/value`` or ``/maps/policy/<action>``) is a y-up 2-D scene in the
plane's scene units (``heatmaps.MapPlane``): the image over the map's rectangle, a colour
bar to its right with the colour range written above and below it, rulers along the left
and bottom edges titled with the state components and their units, and fixed bounds, so
the framing never jumps. The stored samples (``<origin>/samples``) start hidden.
"""

from __future__ import annotations

from dataclasses import dataclass

import rerun.blueprint as rrb

from lrsel.inspect.bodies import Camera
from lrsel.inspect.heatmaps import MapPlane
from lrsel.spec import TaskSpec

__all__ = ["BAR_ROWS", "MapFrame", "blueprint", "map_frame"]

BAR_ROWS = 64  # rows of the colour bar's gradient image


@dataclass(frozen=True)
class MapFrame:
    """Scene placement of one map view (all in scene units).

    ``image_*``: the Transform3D that puts a (H, W) image on the map's rectangle, row 0 at
    the top; ``bar_*`` the same for a (``BAR_ROWS``, 1) gradient right of it;
    ``bar_labels``: where the top and bottom values of the colour range are written;
    ``x_range``/``y_range``: the view's fixed bounds.
    """

    image_translation: tuple[float, float, float]
    image_scale: tuple[float, float, float]
    bar_translation: tuple[float, float, float]
    bar_scale: tuple[float, float, float]
    bar_labels: tuple[tuple[float, float], tuple[float, float]]
    x_range: tuple[float, float]
    y_range: tuple[float, float]


def map_frame(plane: MapPlane) -> MapFrame:
    """The placement of ``plane``'s image, colour bar and labels, and the view bounds."""
    x0, y0, x1, y1 = plane.scene_box()
    w, h = x1 - x0, y1 - y0
    gap, bar = 0.04 * w, 0.05 * w
    bx = x1 + gap
    label = 0.13 * h  # the labels sit this far above and below the bar
    return MapFrame(
        image_translation=(x0, y1, 0.0),
        image_scale=(w / plane.width, -h / plane.height, 1.0),
        bar_translation=(bx, y1, 0.0),
        bar_scale=(bar, -h / BAR_ROWS, 1.0),
        bar_labels=((bx + bar / 2, y1 + label), (bx + bar / 2, y0 - label)),
        x_range=(x0 - 0.16 * w, bx + bar + 0.15 * w),
        y_range=(y0 - 0.26 * h, y1 + 0.2 * h),
    )


def _map_view(name: str, origin: str, plane: MapPlane) -> rrb.Spatial2DView:
    frame = map_frame(plane)
    x, y = plane.titles
    return rrb.Spatial2DView(
        name=name,
        origin=origin,
        visual_bounds=rrb.VisualBounds2D(x_range=frame.x_range, y_range=frame.y_range),
        rulers=rrb.Rulers(True, name_x=x, name_y=y),
        overrides={f"{origin}/samples": rrb.EntityBehavior(visible=False)},
    )


WHOLE_RUN = rrb.TimeRange(
    start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite()
)


def blueprint(
    spec: TaskSpec,
    value_plane: MapPlane | None,
    policy_plane: MapPlane | None,
    camera: Camera,
) -> rrb.Blueprint:
    """The layout for ``spec``: the value map on ``value_plane`` and one policy map per
    action component on ``policy_plane`` (either None: no such view), the bodies seen by
    ``camera``."""
    series = rrb.Tabs(
        rrb.Grid(
            *(rrb.TimeSeriesView(name=n, origin=f"/state/{n}") for n in spec.state_names),
            name="State",
        ),
        rrb.TimeSeriesView(name="Action", origin="/action"),
        rrb.TimeSeriesView(name="Reward", origin="/reward"),
    )
    learning = rrb.TimeSeriesView(
        name="Learning curve",
        origin="/trial",
        contents=["/trial/return", "/trial/discounted_return"],
        axis_x=rrb.TimeAxis(view_range=WHOLE_RUN),
        plot_legend=rrb.PlotLegend(visible=True),
    )
    maps = []
    if value_plane is not None:
        maps.append(_map_view("Value V", "/maps/value", value_plane))
    if policy_plane is not None:
        maps += [
            _map_view(f"Policy {a}", f"/maps/policy/{a}", policy_plane) for a in spec.action_names
        ]
    trials = rrb.TextLogView(
        name="Trials",
        origin="/trials",
        columns=rrb.TextLogColumns(
            timeline_columns=[
                rrb.encodings.TimelineColumn(t, visible=t in ("trial", "step"))
                for t in ("trial", "step", "sim_time", "log_time")
            ],
            text_log_columns=[
                rrb.encodings.TextLogColumn(kind, visible=kind == "Body")
                for kind in ("Body", "EntityPath", "LogLevel")
            ],
        ),
    )
    docs = rrb.Tabs(
        rrb.TextDocumentView(name="Map legend", origin="/maps/legend"),
        trials,
        rrb.TextDocumentView(name="Configuration", origin="/config"),
    )
    bodies = rrb.Spatial3DView(
        name="Bodies",
        origin="/world",
        eye_controls=rrb.EyeControls3D(
            kind=rrb.components.Eye3DKind.Orbital,
            position=camera.position,
            look_target=camera.target,
            eye_up=camera.up,
        ),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(learning, series),
            *([rrb.Vertical(*maps)] if maps else []),
            rrb.Vertical(bodies, docs, row_shares=[3, 2]),
            column_shares=[1, 1.2, 1] if maps else [1, 1],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline="trial", state="collapsed"),
    )
