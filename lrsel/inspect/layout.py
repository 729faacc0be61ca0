"""The blueprint sent with every recording: the layout the viewer opens on.

Three columns: the learning curve above the per-step time series (state, action, reward);
the value and policy heat maps with the trial's trajectory; the 3-D bodies above the maps'
legend and the run's configuration. The time panel starts on the ``step`` timeline.
"""

from __future__ import annotations

import rerun.blueprint as rrb

from lrsel.spec import TaskSpec


def blueprint(spec: TaskSpec, plane: str, value: bool, policy: bool) -> rrb.Blueprint:
    """The layout for ``spec``, with the value map (``value``) and one policy map per action
    component (``policy``) over the state-space plane called ``plane``."""
    series = rrb.Tabs(
        rrb.Grid(
            *(rrb.TimeSeriesView(name=n, origin=f"/state/{n}") for n in spec.state_names),
            name="State",
        ),
        rrb.TimeSeriesView(name="Action (applied, greedy)", origin="/action"),
        rrb.TimeSeriesView(name="Reward", origin="/reward"),
    )
    learning = rrb.TimeSeriesView(
        name="Learning curve",
        origin="/trial",
        contents=["/trial/return", "/trial/discounted_return"],
        plot_legend=rrb.PlotLegend(visible=True),
    )
    maps = []
    if value:
        maps.append(rrb.Spatial2DView(name=f"Value V over {plane}", origin="/maps/value"))
    if policy:
        views = [
            rrb.Spatial2DView(name=f"Policy {a} over {plane}", origin=f"/maps/policy/{a}")
            for a in spec.action_names
        ]
        maps.append(rrb.Tabs(*views))
    docs = rrb.Tabs(
        rrb.TextDocumentView(name="Map legend", origin="/maps/legend"),
        rrb.TextDocumentView(name="Configuration", origin="/config"),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(learning, series),
            *([rrb.Vertical(*maps)] if maps else []),
            rrb.Vertical(
                rrb.Spatial3DView(name="Bodies", origin="/world"), docs, row_shares=[3, 1]
            ),
        ),
        rrb.TimePanel(timeline="step"),
        collapse_panels=False,
    )
