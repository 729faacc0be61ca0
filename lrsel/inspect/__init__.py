"""Inspecting runs in the rerun viewer (``lrsel run ... --rerun FILE.rrd|spawn|connect``).

Importing this package does not import rerun; ``lrsel.inspect.recording`` (the
``RerunRecorder`` observer) and ``lrsel.inspect.layout`` (the blueprint) do.

Timelines: ``step`` (control step of the repetition, counted across trials), ``sim_time``
(simulated interaction time at the end of that step, s) and ``trial``. A step's row holds the
action applied during it and the state and reward at its end.

Entity paths (``<x>`` is a name from the task spec, e.g. ``theta``, ``psi1``, ``u``, ``tau1``):

========================================  =========================================================
``/config``                               resolved run configuration (markdown + JSON), static
``/state/<state>``                        per step: state component, series named "<state> [unit]"
``/action/applied/<action>``              per step: applied (clipped) action
``/action/greedy/<action>``               per step: greedy action before exploration (VGBP)
``/reward``                               per step: reward r(k+1)
``/trial/return``                         per trial: return
``/trial/discounted_return``              per trial: discounted return
``/trial/steps``                          per trial: control steps
``/maps/value/image``                     value function V as a DepthImage (float32, colour map
                                          and range), every ``--rerun-every`` trials
``/maps/value/trajectory``                per trial: the trajectory, in the map's pixel coordinates
``/maps/value/model_samples``             process model's stored samples [s] on the map plane
``/maps/policy/<action>/image``           greedy policy per action component, colour range = bounds
``/maps/policy/<action>/trajectory``      per trial: the trajectory on that map
``/maps/legend``                          axes, slice, colour maps and value ranges of the maps
``/world/<body>``                         per step: body pose (Transform3D, world frame, m)
``/world/<body>/<geom>``                  the body's geometry from the compiled model, static
``/world/<geom>``                         geometry of the world body (fixed), static
========================================  =========================================================

The maps' plane is the whole state space of the pendulum, (θ, ω), and for the arm the
(ψ1, ψ2) slice at zero velocity; ``/maps/legend`` and the view titles name it.
"""


def make_recorder(sink, every: int | None):
    """A ``RerunRecorder`` for ``sink``; as a ``functools.partial`` it is the picklable
    observer factory of ``run_experiment``, and it imports rerun in the recording worker
    only."""
    from lrsel.inspect.recording import RerunRecorder

    return RerunRecorder(sink, every)
