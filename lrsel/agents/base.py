"""The agent interface every lrsel agent implements, and its parameter declarations.

Life cycle, driven by ``lrsel.experiment``:

    agent = AgentClass(task_spec, params, rng)     # params: resolved, validated dict
    for each trial:
        agent.begin_trial(s0)
        repeat: a = agent.act(s); (env step) agent.observe(s, a, r, s_next, terminal)
        agent.end_trial()

``s`` is the observation vector ``obs["state"]`` (task state order, periodic components
wrapped, saturated as the task says). ``a`` is what the agent asked for; the environment
clips it. ``terminal`` is True only for a true termination (not for the time limit).
In greedy mode (``agent.greedy = True``) an agent neither explores nor learns.
An agent may read the task's reward function (``task.reward``) where its algorithm allows;
it never reads the physics.
"""

from __future__ import annotations

import pickle
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from lrsel.errors import UserError
from lrsel.spec import TaskSpec


@dataclass(frozen=True)
class Param:
    """A documented learning parameter: default value (per task if a dict) and meaning."""

    default: Any
    doc: str

    def default_for(self, task: str) -> Any:
        if isinstance(self.default, dict):
            return self.default.get(task, self.default.get("*"))
        return self.default


def _convert(key: str, text: str, like: Any) -> Any:
    """Parse ``text`` (from ``--set key=text``) into the type of the default ``like``."""
    try:
        if isinstance(like, bool):
            if text.lower() in ("1", "true", "yes", "on"):
                return True
            if text.lower() in ("0", "false", "no", "off"):
                return False
            raise ValueError
        if isinstance(like, int):
            return int(text)
        if isinstance(like, float):
            value = float(text)
            if not np.isfinite(value):
                raise ValueError
            return value
        if isinstance(like, (list, tuple)):
            return [float(x) for x in text.strip("[]()").split(",")]
    except ValueError:
        kind = "true/false" if isinstance(like, bool) else type(like).__name__
        raise UserError(f"parameter {key}={text!r}: expected a {kind}") from None
    return text


class Agent:
    """Base class: subclasses set ``name``, ``description`` and ``params``."""

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    params: ClassVar[dict[str, Param]] = {}

    def __init__(self, task: TaskSpec, params: dict[str, Any], rng: np.random.Generator) -> None:
        self.task = task
        self.p = dict(params)
        self.rng = rng
        self.greedy = False

    @classmethod
    def resolve_params(
        cls, task: TaskSpec, overrides: dict[str, str] | None = None
    ) -> dict[str, Any]:
        """Defaults for ``task`` with ``--set`` overrides applied; unknown keys are errors."""
        resolved = {k: p.default_for(task.name) for k, p in cls.params.items()}
        for key, text in (overrides or {}).items():
            if key not in cls.params:
                valid = ", ".join(sorted(cls.params)) or "(none)"
                raise UserError(f"agent {cls.name} has no parameter {key!r}; valid keys: {valid}")
            resolved[key] = _convert(key, text, resolved[key])
        return resolved

    def begin_trial(self, s0: np.ndarray) -> None:
        """A trial starts in observation ``s0``."""

    def act(self, s: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def observe(
        self, s: np.ndarray, a: np.ndarray, r: float, s_next: np.ndarray, terminal: bool
    ) -> None:
        """One transition; ``terminal`` marks a true termination (no bootstrapping)."""

    def end_trial(self) -> None:
        """The trial has ended (terminated or timed out)."""

    def save(self, path: Path) -> None:
        """Write the learned state (critic, model, random state, ...) to one file, a pickle."""
        from lrsel.records import atomic_write_bytes

        blob = {
            "agent": self.name,
            "task": self.task.name,
            "params": self.p,
            "state": self.__dict__,
        }
        atomic_write_bytes(Path(path), pickle.dumps(blob, protocol=pickle.HIGHEST_PROTOCOL))

    @classmethod
    def load(cls, path: Path) -> Agent:
        """Read an agent written by ``save`` (only load files you trust: it is a pickle)."""
        blob = pickle.loads(Path(path).read_bytes())
        if blob.get("agent") != cls.name:
            raise UserError(f"{path} holds agent {blob.get('agent')!r}, not {cls.name!r}")
        agent = cls.__new__(cls)
        agent.__dict__.update(blob["state"])
        return agent
