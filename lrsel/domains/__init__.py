"""Domains: one MJCF model each, a ``Physics`` subclass with named accessors and the task state.

The task logic (rewards, resets, termination, observation) is generic and spec-driven
(``lrsel.domains.task.SpecTask``); a new domain needs only an MJCF file, a spec and, if its
state is not simply its joints, a ``TaskPhysics`` subclass registered here.
"""

from lrsel.domains.arm import ArmPhysics
from lrsel.domains.base import TaskPhysics
from lrsel.domains.pendulum import PendulumPhysics

PHYSICS = {"pendulum": PendulumPhysics, "arm": ArmPhysics}

__all__ = ["PHYSICS", "ArmPhysics", "PendulumPhysics", "TaskPhysics"]
