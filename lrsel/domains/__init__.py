"""Domains: one MJCF model each, a ``TaskPhysics`` subclass with named accessors and the task
state, and everything else lrsel needs to know about the model (``lrsel.domains.base.Domain``):
its element names, its model-mismatch effects and how its optimal-control references start.

The task logic (rewards, resets, termination, observation) is generic and spec-driven
(``lrsel.domains.task.SpecTask``). A new domain is an MJCF file, a module here defining
``DOMAIN``, and an entry in ``DOMAINS``.
"""

from lrsel.domains import arm, pendulum
from lrsel.domains.arm import ArmPhysics
from lrsel.domains.base import Domain
from lrsel.domains.pendulum import PendulumPhysics
from lrsel.domains.physics import TaskPhysics
from lrsel.errors import unknown

DOMAINS: dict[str, Domain] = {d.name: d for d in (pendulum.DOMAIN, arm.DOMAIN)}
PHYSICS = {name: d.physics for name, d in DOMAINS.items()}


def domain_of(name: str) -> Domain:
    """The domain called ``name``; a ``UserError`` listing the known ones otherwise."""
    if name not in DOMAINS:
        raise unknown("domain", name, DOMAINS)
    return DOMAINS[name]


__all__ = [
    "DOMAINS", "PHYSICS", "ArmPhysics", "Domain", "PendulumPhysics", "TaskPhysics", "domain_of",
]  # fmt: skip
