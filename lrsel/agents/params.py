"""Typed, documented learning parameters and their resolution for a task.

An agent declares its parameters as ``Param`` objects: meaning, type, limits and, where the
value is a scale of the task rather than of the algorithm, no default (the task file supplies
it). A parameter's value is resolved, lowest priority first, from

1. its declaration's ``default``;
2. the task file's task-wide table ``[agents."*"]`` (key ``shared``, default the name), the
   scales every agent shares (exploration σ, RBF grid, process-model N, K and W);
3. the task file's table of that agent, ``[agents.<name>]`` (the thesis' tuned values);
4. overrides (``--set key=value`` text, or typed values from Python and sweeps).

Every value passes ``Param.convert``: text or a typed value becomes exactly the declared type
(integers stay integers, ``2.5`` is not an integer, vectors have the declared length), or a
``ParamError`` names the parameter and what is accepted.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from lrsel.errors import UserError

if TYPE_CHECKING:
    from lrsel.spec import TaskSpec

__all__ = [
    "REQUIRED",
    "Param",
    "ParamError",
    "Bool",
    "Choice",
    "Float",
    "Floats",
    "Int",
    "Ints",
    "parse_bool",
    "resolve",
]

Kind = Literal["int", "float", "bool", "choice", "ints", "floats"]
Length = int | Literal["state", "action", "state+action"] | None


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED: Any = _Required()
"""Default of a parameter whose value must come from the task file (a task scale); ``...``
in a declaration means the same."""


class ParamError(UserError):
    """A parameter value that does not fit its declaration (one line, CLI exit 2)."""


_TRUE, _FALSE = ("1", "true", "yes", "on"), ("0", "false", "no", "off")


def parse_bool(text: str) -> bool | None:
    """``true/false``, ``yes/no``, ``on/off``, ``1/0`` (any case) → bool; anything else None."""
    t = text.strip().lower()
    return True if t in _TRUE else False if t in _FALSE else None


@dataclass(frozen=True)
class Param:
    """One learning parameter: what it means, its type and the values it accepts.

    ``minimum``/``maximum`` bound every entry (``above``/``below`` exclude the bound);
    ``choices`` lists the values of a ``choice``; ``length`` fixes a vector's size, as a
    number or as the task's ``"state"``, ``"action"`` or ``"state+action"`` dimension;
    ``shared`` names the key of the task-wide table this parameter takes its value from
    (default: its own name); ``unit`` is shown in ``lrsel list``.
    """

    kind: Kind
    doc: str
    default: Any = REQUIRED

    minimum: float | None = None
    maximum: float | None = None
    above: bool = False
    below: bool = False
    choices: tuple[str, ...] = ()
    length: Length = None
    shared: str | None = None
    unit: str = ""
    auto: bool = False
    """Also accept the word ``auto`` (kept as the string ``"auto"``): the agent then chooses
    the value itself (a learning-parameter-free option)."""
    neutral: bool = False
    """The default reproduces the agent exactly as it was before this parameter existed (a
    parameter added later): at its default it stays out of a run's fingerprint
    (:func:`lrsel.runs.fingerprinted_params`), so run folders written before it was added
    are still continued and read."""

    def __post_init__(self) -> None:
        if self.default is Ellipsis:
            object.__setattr__(self, "default", REQUIRED)

    @property
    def is_vector(self) -> bool:
        return self.kind in ("ints", "floats")

    def accepted(self, task: TaskSpec | None = None) -> str:
        """What the parameter accepts, in words (for errors and ``lrsel list``)."""
        if self.auto:
            return self._accepted(task) + ", or auto"
        return self._accepted(task)

    def _accepted(self, task: TaskSpec | None) -> str:
        if self.kind == "bool":
            return "true or false"
        if self.kind == "choice":
            return "one of " + ", ".join(self.choices)
        word = "an integer" if self.kind in ("int", "ints") else "a finite number"
        limits = []
        if self.minimum is not None:
            limits.append(f"{'>' if self.above else '>='} {self.minimum:g}")
        if self.maximum is not None:
            limits.append(f"{'<' if self.below else '<='} {self.maximum:g}")
        text = word + (" " + " and ".join(limits) if limits else "")
        if not self.is_vector:
            return text
        n = self.expected_length(task)
        count = f"{n} values" if n is not None else "a list of values"
        where = f" (one per {self.length} component)" if isinstance(self.length, str) else ""
        return f"{count}{where}, comma-separated, each {text}"

    def expected_length(self, task: TaskSpec | None) -> int | None:
        if isinstance(self.length, int) or self.length is None:
            return self.length
        if task is None:
            return None
        return {
            "state": task.state_dim,
            "action": task.action_dim,
            "state+action": task.state_dim + task.action_dim,
        }[self.length]

    # -- conversion -------------------------------------------------------------------
    def convert(self, key: str, value: Any, task: TaskSpec | None = None) -> Any:
        """``value`` (command-line text or a typed value) as this parameter's type.

        Raises ``ParamError`` naming ``key``, the value and what is accepted.
        """
        if self.auto and isinstance(value, str) and value.strip().lower() == "auto":
            return "auto"
        try:
            if self.kind == "bool":
                return self._bool(value)
            if self.kind == "choice":
                return self._choice(value)
            if self.is_vector:
                return self._vector(value, task)
            return self._number(value)
        except (ValueError, TypeError):
            raise ParamError(
                f"parameter {key}={_show(value)}: expected {self.accepted(task)}"
            ) from None

    def _bool(self, value: Any) -> bool:
        if isinstance(value, (bool, np.bool_)):
            return bool(value)
        if isinstance(value, str) and (b := parse_bool(value)) is not None:
            return b
        raise ValueError

    def _choice(self, value: Any) -> str:
        if isinstance(value, str) and value.strip() in self.choices:
            return value.strip()
        raise ValueError

    def _scalar(self, value: Any) -> float | int:
        if isinstance(value, (bool, np.bool_)):
            raise ValueError
        if isinstance(value, str):
            text = value.strip()
            try:
                value = int(text)
            except ValueError:
                value = float(text)
        if isinstance(value, (int, np.integer)):
            x: float | int = int(value)
        elif isinstance(value, (float, np.floating)):
            x = float(value)
        else:
            raise TypeError
        if not math.isfinite(x):
            raise ValueError
        if self.kind in ("int", "ints"):
            if isinstance(x, float):
                if not x.is_integer():
                    raise ValueError
                x = int(x)
        else:
            x = float(x)
        if self.minimum is not None and (x <= self.minimum if self.above else x < self.minimum):
            raise ValueError
        if self.maximum is not None and (x >= self.maximum if self.below else x > self.maximum):
            raise ValueError
        return x

    def _number(self, value: Any) -> float | int:
        if isinstance(value, (list, tuple, np.ndarray)):
            raise TypeError
        return self._scalar(value)

    def _vector(self, value: Any, task: TaskSpec | None) -> list:
        if isinstance(value, str):
            text = value.strip().strip("[]()").strip()
            items: Sequence[Any] = [t for t in text.split(",")] if text else []
        elif isinstance(value, (list, tuple, np.ndarray)):
            items = list(np.asarray(value, dtype=object).ravel()) if np.ndim(value) else []
        else:
            items = [value]
        out = [self._scalar(x) for x in items]
        n = self.expected_length(task)
        if not out or (n is not None and len(out) != n):
            raise ValueError
        return out


def _show(value: Any) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, np.ndarray):
        value = value.tolist()
    return repr(value)


# -- declarations ---------------------------------------------------------------------
def Int(default: Any, doc: str, minimum: int | None = None, maximum: int | None = None, **kw):
    """An integer parameter (counts, memory sizes, intervals)."""
    return Param("int", doc, default, minimum, maximum, **kw)


def Float(
    default: Any,
    doc: str,
    minimum: float | None = None,
    maximum: float | None = None,
    **kw,
) -> Param:
    """A finite real parameter (``above=True`` excludes ``minimum``, e.g. a positive rate)."""
    return Param("float", doc, default, minimum, maximum, **kw)


def Bool(default: Any, doc: str, **kw) -> Param:
    return Param("bool", doc, default, **kw)


def Choice(default: Any, doc: str, choices: Sequence[str], **kw) -> Param:
    return Param("choice", doc, default, choices=tuple(choices), **kw)


def Ints(default: Any, doc: str, length: Length = None, minimum: int | None = None, **kw):
    """A vector of integers, e.g. RBF centres per state dimension."""
    return Param("ints", doc, default, minimum, length=length, **kw)


def Floats(default: Any, doc: str, length: Length = None, **kw) -> Param:
    """A vector of finite reals, e.g. bounds or scalings per state component."""
    return Param("floats", doc, default, length=length, **kw)


# -- resolution ------------------------------------------------------------------------
def task_defaults(task: TaskSpec, agent: str, params: Mapping[str, Param]) -> dict[str, Any]:
    """The values ``task`` supplies for ``agent``'s ``params``: the task-wide table's entries
    the agent declares (by their ``shared`` key), then the agent's own table."""
    tables = getattr(task, "agent_defaults", {}) or {}
    shared, own = tables.get("*", {}), tables.get(agent, {})
    out: dict[str, Any] = {}
    for key, p in params.items():
        name = p.shared or key
        if name in shared:
            out[key] = shared[name]
    out.update({k: v for k, v in own.items() if k in params})
    return out


def resolve(
    agent: str,
    params: Mapping[str, Param],
    task: TaskSpec,
    overrides: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Every parameter of ``agent`` for ``task``: declaration < task-wide table < the agent's
    table < ``overrides``, each value converted and checked. Unknown override keys and
    parameters left without a value are ``UserError``s."""
    overrides = dict(overrides or {})
    unknown_keys = sorted(set(overrides) - set(params))
    if unknown_keys:
        valid = ", ".join(sorted(params)) or "(none)"
        raise UserError(f"agent {agent} has no parameter {unknown_keys[0]!r}; valid keys: {valid}")
    raw = {k: p.default for k, p in params.items()}
    raw.update(task_defaults(task, agent, params))
    raw.update(overrides)
    missing = [k for k, v in raw.items() if v is REQUIRED]
    if missing:
        where = f'[agents."*"] or [agents.{agent}] of the task file {task.name}'
        raise UserError(
            f"agent {agent} needs {', '.join(missing)} for task {task.name}: set "
            f"{'it' if len(missing) == 1 else 'them'} in {where}, or with --set"
        )
    return {k: params[k].convert(k, v, task) for k, v in raw.items()}
