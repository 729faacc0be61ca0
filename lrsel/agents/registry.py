"""The agent registry: ``@register(name, tags)`` next to each agent class.

Tags name families and sources, e.g. ``critic-only``, ``actor-critic``, ``value-based``,
``model-learning``, ``baseline`` and the thesis chapter (``ch4``, ``ch6``, ``ch8``). The
first tag is the family ``lrsel list`` groups by; sweeps and tests select agents by tag.
"""

from __future__ import annotations

from collections.abc import Callable

from lrsel.errors import UserError, unknown

__all__ = ["AGENTS", "FAMILIES", "agent_class", "register", "tagged"]

AGENTS: dict = {}
FAMILIES = ("baseline", "critic-only", "actor-critic", "value-based")


def register(name: str, tags: tuple[str, ...]) -> Callable[[type], type]:
    """Class decorator: register the agent under ``name`` with ``tags`` (family first)."""
    if not tags or tags[0] not in FAMILIES:
        raise ValueError(f"agent {name}: the first tag must be a family, one of {FAMILIES}")

    def add(cls: type) -> type:
        if name in AGENTS:
            raise ValueError(f"agent {name!r} is registered twice")
        cls.name, cls.tags = name, tuple(tags)
        AGENTS[name] = cls
        return cls

    return add


def agent_class(name: str):
    """The agent class registered as ``name``; ``UserError`` listing the names otherwise."""
    _load_all()
    if name not in AGENTS:
        raise unknown("agent", name, AGENTS)
    return AGENTS[name]


def tagged(tag: str) -> list[str]:
    """Names of the agents carrying ``tag``, in registration order."""
    _load_all()
    if not any(tag in cls.tags for cls in AGENTS.values()):
        tags = {t for cls in AGENTS.values() for t in cls.tags}
        raise UserError(f"no agent is tagged {tag!r}; tags: {', '.join(sorted(tags))}")
    return [n for n, cls in AGENTS.items() if tag in cls.tags]


def _load_all() -> None:
    import lrsel.agents  # noqa: F401 - importing the package registers every agent
