"""Inspecting runs in the rerun viewer (``lrsel run ... --rerun FILE.rrd|spawn|connect``).

Importing this package does not import rerun; ``lrsel.inspect.recording`` (the
``RerunRecorder`` observer) and ``lrsel.inspect.layout`` (the blueprint) do.

Timelines: ``trial`` (the recording opens on it), ``step`` (control step of the repetition,
counted across trials) and ``sim_time`` (simulated interaction time at the end of that step,
s). A step's row holds the action applied during it and the state and reward at its end.

Entity paths (``<x>`` is a name from the task spec, e.g. ``theta``, ``psi1``, ``u``, ``tau1``;
``<map>`` is ``value`` or ``policy/<action>``):

========================================  =========================================================
``/config``                               resolved run configuration (markdown + JSON), static
``/state/<state>``                        per step: state component, series named "<state> [unit]"
``/action/applied/<action>``              per step: applied (clipped) action
``/action/greedy/<action>``               per step: greedy action before exploration
``/reward``                               per step: reward r(k+1)
``/trial/return``                         per trial (at its last step): return
``/trial/discounted_return``              per trial: discounted return
``/trial/steps``                          per trial: control steps
``/trials``                               per trial (at its first step): a one-line summary
``/maps/<map>``                           the map's 2-D scene: y up, in the plane's scene units
``/maps/value/image``                     value function V as a DepthImage (float32, colour map,
                                          range = min … max); placed by a static Transform3D
``/maps/policy/<action>/image``           greedy action component, colour range = action bounds
``/maps/<map>/colour_bar``                the colour map's gradient right of the map, static
``/maps/<map>/colour_range``              the colour range's ends, written above and below it
``/maps/<map>/trajectory``                per trial (at its first step): the trajectory
``/maps/value/samples/<name>``            the agent's ``stored_samples()`` (e.g. "process model",
                                          "critic"), hidden in the blueprint
``/maps/legend``                          the maps' plane, slice, pixels, colour maps and ranges
``/world/<body>``                         per step: body pose (Transform3D, world frame, m)
``/world/<body>/<geom>``                  the body's geometry from the compiled model, static
``/world/<geom>``                         geometry of the world body (fixed), static
========================================  =========================================================

Maps are logged for the initial agent (step 0), after the first and the last trial and as
``--rerun-every`` says in between, so every point of the timeline shows the latest ones.
Their plane is the whole state space of the pendulum, (θ, ω), and for the arm the (ψ1, ψ2)
slice at zero velocity; ``/maps/legend`` names it. Scene units are the x component's unit
and the y component's in a power of ten of its unit (``heatmaps.MapPlane.y_factor``: ω in
10 rad/s), so the view's rulers read state values.
"""


def make_recorder(sink, every: int | None):
    """A ``RerunRecorder`` for ``sink``; as a ``functools.partial`` it is the picklable
    observer factory of ``run_experiment``, and it imports rerun in the recording worker
    only."""
    from lrsel.inspect.recording import RerunRecorder

    return RerunRecorder(sink, every)
