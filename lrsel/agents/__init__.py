"""Agents, registered by name with tags (``lrsel.agents.registry``).

Importing this package imports every agent module, which registers its classes.
"""

from __future__ import annotations

from lrsel.agents import actor_critic, baselines, mlac, value_based, vgbp  # noqa: F401 - registration
from lrsel.agents.base import Agent
from lrsel.agents.params import Param
from lrsel.agents.registry import AGENTS, FAMILIES, agent_class, register, tagged

__all__ = ["AGENTS", "FAMILIES", "Agent", "Param", "agent_class", "register", "tagged"]
