"""Agents registered by name."""

from __future__ import annotations

from lrsel.agents.base import Agent, Param
from lrsel.agents.baselines import RandomAgent, ZeroAgent
from lrsel.agents.vgbp import VgbpLlr, VgbpLstd, VgbpTd
from lrsel.errors import unknown

AGENTS: dict[str, type[Agent]] = {
    cls.name: cls for cls in (ZeroAgent, RandomAgent, VgbpLstd, VgbpLlr, VgbpTd)
}


def agent_class(name: str) -> type[Agent]:
    if name not in AGENTS:
        raise unknown("agent", name, AGENTS)
    return AGENTS[name]


__all__ = ["AGENTS", "Agent", "Param", "agent_class"]
