"""The agent interface every lrsel agent implements.

Life cycle, driven by ``lrsel.experiment``::

    agent = AgentClass.build(task_spec, overrides, rng)   # or AgentClass(task, resolved, rng)
    for each trial:
        agent.begin_trial(s0)
        repeat: a = agent.act(s); (env step) agent.observe(s, a, r, s_next, terminal)
        agent.end_trial()

``s`` is the observation vector ``obs["state"]`` (task state order, periodic components
wrapped, saturated as the task says). ``terminal`` is True only for a true termination (not
for the time limit). In greedy mode (``agent.greedy = True``) an agent neither explores nor
learns. An agent may read the task's reward function (``task.reward_Q``/``reward_P``) where
its algorithm allows; it never reads the physics.

Rules every agent follows:

* ``act(s)`` returns the action to apply and sets ``last_greedy_action``, the action it would
  take without exploration (``None`` if it has no such notion).
* ``greedy_action(s)`` has no side effects: it changes no learned value, no cache that
  changes a later result, and draws no random number. Calling it between two steps of a run
  leaves the run bit for bit unchanged.
* Stochastic actors return the *unclipped* sample; the environment clips it to the action
  box, and the score ψ = ∂ln π/∂ϑ uses the drawn action (thesis Appendix A-1-2).
* On-policy value learners (Sarsa) may choose the next action inside ``observe`` (they need
  it for the TD target) and return exactly that action from the next ``act``.
* What a viewer shows comes from documented methods, never from attributes:
  ``value_map``, ``policy_map``, ``state_domain`` and ``stored_samples``.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from lrsel.agents.params import Param, resolve
from lrsel.errors import UserError
from lrsel.features.base import grid_states
from lrsel.spec import TaskSpec

__all__ = ["Agent", "available_memory"]

FILE_FORMAT = "lrsel-agent/1"


def available_memory() -> int:
    """Bytes of memory available to a new allocation (``MemAvailable``, else physical)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


class Agent:
    """Base class. Subclasses are registered with ``lrsel.agents.registry.register`` and set
    ``params``; the first line of their docstring is their description in ``lrsel list``."""

    name: ClassVar[str] = ""
    tags: ClassVar[tuple[str, ...]] = ()
    params: ClassVar[dict[str, Param]] = {}
    actor_updates: int = 0
    """Actor updates made so far (cumulative over trials; 0 for agents without an actor)."""
    fast_value_map: ClassVar[bool] = False
    """True when ``value_map`` costs about one small product per axis (a linear critic on a
    separable grid), so a viewer may draw it at a fine resolution."""
    actor_updates: int = 0
    """How many times the agent has updated its actor so far (cumulative; an actor-critic
    increments it at every actor update). The runner writes each trial's increment to the
    CSV (THESIS-AC M7); agents without a separate actor leave it at 0."""

    def __init__(self, task: TaskSpec, params: dict[str, Any], rng: np.random.Generator) -> None:
        self.task = task
        self.p = dict(params)
        self.rng = rng
        self.greedy = False
        self.last_greedy_action: np.ndarray | None = None

    @classmethod
    def description(cls) -> str:
        return (cls.__doc__ or "").strip().splitlines()[0] if cls.__doc__ else ""

    # -- parameters and construction ---------------------------------------------------
    @classmethod
    def resolve_params(
        cls, task: TaskSpec, overrides: Mapping[str, Any] | None = None
    ) -> dict[str, Any]:
        """The typed parameter values for ``task`` (see ``lrsel.agents.params``)."""
        params = resolve(cls.name, cls.params, task, overrides)
        cls.check_resources(task, params)
        return params

    @classmethod
    def memory_bytes(cls, task: TaskSpec, params: dict[str, Any]) -> dict[str, float]:
        """Estimated memory of the agent's largest blocks, bytes by parameter (none here)."""
        return {}

    @classmethod
    def check_resources(cls, task: TaskSpec, params: dict[str, Any]) -> None:
        """A ``UserError`` if the blocks ``params`` ask for cannot fit in memory."""
        need = cls.memory_bytes(task, params)
        total, available = sum(need.values()), available_memory()
        if total > 0.8 * available:
            biggest = max(need, key=need.get)
            raise UserError(
                f"agent {cls.name}: {biggest}={params.get(biggest)} needs about "
                f"{total / 2**30:.3g} GiB, more than the {available / 2**30:.3g} GiB available"
            )

    @classmethod
    def build(
        cls,
        task: TaskSpec,
        overrides: Mapping[str, Any] | None = None,
        rng: np.random.Generator | int | None = None,
    ) -> Agent:
        """Resolve, check and construct; invalid values become one-line ``UserError``s."""
        params = cls.resolve_params(task, overrides)
        if not isinstance(rng, np.random.Generator):
            rng = np.random.default_rng(rng)
        try:
            return cls(task, params, rng)
        except (ValueError, TypeError) as exc:
            if isinstance(exc, UserError):
                raise
            raise UserError(f"agent {cls.name}: {exc}") from None

    # -- the learning loop -------------------------------------------------------------
    def bind_variant(self, effects: Mapping[str, Any]) -> None:
        """The run's variant effects (``lrsel.variants``, e.g. its declared ``delay``), given
        once before the first trial of a fresh agent. Default: ignored. An agent may read
        what the thesis' agent knew of its plant (the delay its predictor removes), never
        the physics."""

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

    def greedy_action(self, s: np.ndarray) -> np.ndarray:
        """The action without exploration at ``s`` (no side effects, see the module rules)."""
        raise NotImplementedError(f"agent {self.name} has no greedy action")

    def actor_parameters(self) -> np.ndarray | None:
        """The actor's parameter vector ϑ (read only, no copy needed), for the divergence
        test (THESIS-AC M6: non-finite or ‖ϑ‖∞ > 10³); ``None`` if the agent has no
        explicit actor parameters."""
        return None

    # -- what a viewer shows -----------------------------------------------------------
    def value_map(self, axes: Sequence[np.ndarray | float]) -> np.ndarray | None:
        """The agent's state-value estimate V on the tensor grid spanned by ``axes`` (one
        coordinate array or fixed value per state component), shape ``(P_0, …, P_{n-1})``;
        ``None`` if the agent has no value function."""
        return None

    def policy_map(self, axes: Sequence[np.ndarray | float]) -> np.ndarray | None:
        """The greedy action on that grid, shape ``(P_0, …, P_{n-1}, m)``; ``None`` if the
        agent has none. Default: ``greedy_action`` at every grid state."""
        S, shape = grid_states(axes, self.task.state_dim)
        try:
            A = np.array([self.greedy_action(s) for s in S], dtype=float)
        except NotImplementedError:
            return None
        return A.reshape(*shape, self.task.action_dim)

    def state_domain(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(low, high) of the states the agent's approximators cover, state units; ``None``
        if they cover no particular box (a viewer then uses the task's ranges)."""
        return None

    def stored_samples(self) -> dict[str, np.ndarray]:
        """States held by memory-based components, e.g. ``{"process model": (K, n)}``."""
        return {}

    # -- persistence -------------------------------------------------------------------
    def save(self, path: Path) -> None:
        """Write the whole agent (learned state, parameters, random state) to one file."""
        from lrsel.records import atomic_write_bytes

        blob = {
            "format": FILE_FORMAT,
            "agent": self.name,
            "task": self.task.name,
            "task_fingerprint": task_fingerprint(self.task),
            "params": self.p,
            "state": self.__dict__,
        }
        atomic_write_bytes(Path(path), pickle.dumps(blob, protocol=pickle.HIGHEST_PROTOCOL))

    @classmethod
    def load(cls, path: Path, task: TaskSpec | None = None) -> Agent:
        """Read an agent written by ``save``; with ``task``, check it was trained on it.

        Only load files you trust: it is a pickle. A damaged or foreign file, another agent
        or another task is a one-line ``UserError``.
        """
        path = Path(path)
        try:
            blob = pickle.loads(path.read_bytes())
        except OSError as exc:
            raise UserError(f"cannot read agent file {path}: {exc.strerror}") from None
        except Exception:  # noqa: BLE001 - any unpickling failure means "not ours"
            raise UserError(f"{path} is not an lrsel agent file (damaged or foreign)") from None
        if not isinstance(blob, dict) or blob.get("format") != FILE_FORMAT:
            raise UserError(f"{path} is not an lrsel agent file (format {FILE_FORMAT})")
        if cls.name and blob["agent"] != cls.name:
            raise UserError(f"{path} holds agent {blob['agent']!r}, not {cls.name!r}")
        if task is not None and blob["task_fingerprint"] != task_fingerprint(task):
            raise UserError(
                f"{path} was trained on task {blob['task']!r} as it was then, not on {task.name!r}"
                " as it is now"
            )
        from lrsel.agents.registry import agent_class

        klass = agent_class(blob["agent"]) if not cls.name else cls
        agent = klass.__new__(klass)
        agent.__dict__.update(blob["state"])
        return agent


def task_fingerprint(task: TaskSpec) -> str:
    """sha256 of what the agent may depend on: the task without its variants and defaults."""
    data = {k: v for k, v in task.to_dict().items() if k not in ("variants", "agent_defaults")}
    return hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()[:16]
