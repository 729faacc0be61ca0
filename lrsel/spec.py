"""Task specifications: TOML files parsed into validated ``TaskSpec``s.

The built-in tasks are ``tasks/NAME.toml`` (installed as ``lrsel/tasks``); any other task file
is named by its path (``lrsel run path/to/mytask.toml``), and its ``model`` is looked up
relative to the file first, then among the shipped models. Every problem in a file is a
``UserError`` naming the file and the key: a missing or unknown key, a wrong type, a
non-finite or negative weight, inconsistent dimensions, an unknown domain, a model that does
not fit its domain, or an agent table with an unknown agent, key or value.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from lrsel.errors import UserError, unknown
from lrsel.resources import models_dir, tasks_dir

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


@dataclass(frozen=True)
class Variant:
    """A named model/environment variant: a description and the effects it applies."""

    name: str
    description: str
    effects: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Termination:
    """Leaving [low, high] on any of ``state_index`` gives ``reward`` and ends the trial."""

    state_index: tuple[int, ...]
    low: float
    high: float
    reward: float


@dataclass(frozen=True)
class Success:
    """|s[i]| < tolerance for every i in ``state_index`` over the last ``hold_time`` s."""

    state_index: tuple[int, ...]
    tolerance: float
    hold_time: float


@dataclass(frozen=True)
class TaskSpec:
    """Everything that defines a task except the physics, which lives in ``model``.

    Times are in seconds; states, actions and rewards in the units listed per component.
    ``agent_defaults`` holds the task file's ``[agents]`` tables: ``"*"`` the scales every
    agent shares, and one table of tuned parameters per agent (``lrsel.agents.params``).
    """

    name: str
    description: str
    source: str
    model: Path
    domain: str
    control_period: float
    time_limit: float
    discount: float
    state_names: tuple[str, ...]
    state_units: tuple[str, ...]
    periodic: np.ndarray
    observation_limit: np.ndarray
    initial_states: np.ndarray
    action_names: tuple[str, ...]
    action_units: tuple[str, ...]
    action_low: np.ndarray
    action_high: np.ndarray
    reward_Q: np.ndarray
    reward_P: np.ndarray
    termination: Termination | None
    success: Success | None
    variants: dict[str, Variant]
    agent_defaults: dict[str, dict[str, Any]] = field(default_factory=dict)
    path: Path | None = None

    @property
    def state_dim(self) -> int:
        return len(self.state_names)

    @property
    def action_dim(self) -> int:
        return len(self.action_names)

    @property
    def steps_per_trial(self) -> int:
        return int(round(self.time_limit / self.control_period))

    def variant(self, name: str) -> Variant:
        if name not in self.variants:
            raise unknown(f"variant of {self.name}", name, self.variants)
        return self.variants[name]

    def to_dict(self) -> dict[str, Any]:
        """The spec as plain JSON-ready data (for run configuration records)."""
        out: dict[str, Any] = {}
        for key, value in self.__dict__.items():
            if isinstance(value, np.ndarray):
                value = value.tolist()
            elif isinstance(value, Path):
                value = value.name if key == "model" else str(value)
            elif isinstance(value, (Termination, Success)):
                value = dict(value.__dict__)
            elif key == "variants":
                value = {
                    k: {"description": v.description, "effects": v.effects}
                    for k, v in value.items()
                }
            out[key] = value
        return out


# -- a small schema checker: every message names the file and the key -----------------------
class _Reader:
    def __init__(self, origin: str) -> None:
        self.origin = origin

    def fail(self, key: str, message: str) -> UserError:
        return UserError(f"task spec {self.origin}: {key}: {message}")

    def table(self, data: dict, key: str, allowed: set[str], required: bool = True) -> dict:
        value = data.get(key)
        if value is None:
            if required:
                raise self.fail(key, "missing")
            return {}
        if not isinstance(value, dict):
            raise self.fail(key, f"expected a table, got {value!r}")
        self.no_unknown(value, key, allowed)
        return value

    def no_unknown(self, table: dict, where: str, allowed: set[str]) -> None:
        extra = sorted(set(table) - allowed)
        if extra:
            raise self.fail(
                f"{where}.{extra[0]}" if where else extra[0],
                f"unknown key; accepted: {', '.join(sorted(allowed))}",
            )

    def get(self, table: dict, where: str, key: str, default: Any = ...) -> Any:
        if key not in table:
            if default is ...:
                raise self.fail(f"{where}.{key}" if where else key, "missing")
            return default
        return table[key]

    def string(self, table: dict, where: str, key: str, default: Any = ...) -> str:
        value = self.get(table, where, key, default)
        if not isinstance(value, str):
            raise self.fail(f"{where}.{key}" if where else key, f"expected text, got {value!r}")
        return value

    def number(
        self, table: dict, where: str, key: str, check=None, what: str = "", default: Any = ...
    ) -> float:
        name = f"{where}.{key}" if where else key
        value = self.get(table, where, key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(name, f"expected a number, got {value!r}")
        x = float(value)
        if not math.isfinite(x) or (check is not None and not check(x)):
            raise self.fail(name, f"expected {what or 'a finite number'}, got {value!r}")
        return x

    def strings(self, table: dict, where: str, key: str, n: int | None = None) -> tuple[str, ...]:
        value = self.get(table, where, key)
        name = f"{where}.{key}"
        if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
            raise self.fail(name, f"expected a list of names, got {value!r}")
        if n is not None and len(value) != n:
            raise self.fail(name, f"expected {n} entries (one per name), got {len(value)}")
        return tuple(value)

    def vector(
        self,
        table: dict,
        where: str,
        key: str,
        n: int,
        check=None,
        what: str = "finite numbers",
        default: Any = ...,
        finite: bool = True,
    ) -> np.ndarray:
        name = f"{where}.{key}"
        value = self.get(table, where, key, default)
        ok = isinstance(value, list) and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
        )
        if not ok:
            raise self.fail(name, f"expected a list of {n} numbers, got {value!r}")
        if len(value) != n:
            raise self.fail(name, f"expected {n} entries (one per component), got {len(value)}")
        arr = np.asarray(value, dtype=float)
        bad = np.isnan(arr) | (~np.isfinite(arr) if finite else False)
        if check is not None:
            bad |= ~check(arr)
        if bad.any():
            raise self.fail(name, f"expected {what}, got {value!r}")
        return arr

    def flags(self, table: dict, where: str, key: str, n: int) -> np.ndarray:
        value = table.get(key, [False] * n)
        if not isinstance(value, list) or not all(isinstance(v, bool) for v in value):
            raise self.fail(f"{where}.{key}", f"expected a list of true/false, got {value!r}")
        if len(value) != n:
            raise self.fail(f"{where}.{key}", f"expected {n} entries, got {len(value)}")
        return np.asarray(value, dtype=bool)

    def indices(self, table: dict, where: str, key: str, n: int) -> tuple[int, ...]:
        value = self.get(table, where, key)
        ok = (
            isinstance(value, list)
            and value
            and all(isinstance(v, int) and not isinstance(v, bool) and 0 <= v < n for v in value)
        )
        if not ok:
            raise self.fail(
                f"{where}.{key}", f"expected state indices in 0..{n - 1}, got {value!r}"
            )
        return tuple(value)


_TOP = {
    "name", "description", "source", "model", "domain", "control_period", "time_limit",
    "discount", "state", "action", "reward", "termination", "success", "variants", "agents",
}  # fmt: skip


def _find_model(name: str, folder: Path | None) -> Path:
    candidates = ([folder / name] if folder is not None else []) + [models_dir() / name]
    for path in candidates:
        if path.is_file():
            return path.resolve()
    return candidates[0]


def parse_spec(data: dict, origin: str, folder: Path | None = None) -> TaskSpec:
    """Validate the parsed TOML ``data`` of one task; ``origin`` names it in error messages,
    ``folder`` is where its model file is looked up first (then the shipped models)."""
    rd = _Reader(origin)
    rd.no_unknown(data, "", _TOP)
    state = rd.table(data, "state", {"names", "units", "periodic", "observation_limit", "initial"})
    action = rd.table(data, "action", {"names", "units", "low", "high"})
    reward = rd.table(data, "reward", {"kind", "Q", "P"})
    names = rd.strings(state, "state", "names")
    n = len(names)
    action_names = rd.strings(action, "action", "names")
    m = len(action_names)

    initial = rd.get(state, "state", "initial")
    ok = isinstance(initial, list) and initial and all(isinstance(r, list) for r in initial)
    rows = [rd.vector({"initial": r}, "state", "initial", n) for r in initial] if ok else None
    if rows is None:
        raise rd.fail("state.initial", f"expected a list of {n}-vectors, got {initial!r}")
    if rd.string(reward, "reward", "kind") != "quadratic":
        raise rd.fail("reward.kind", "expected 'quadratic'")
    model_name = rd.string(data, "", "model")
    model = _find_model(model_name, folder)
    if not model.is_file():
        raise rd.fail("model", f"model file {model_name!r} not found in {model.parent}")
    low = rd.vector(action, "action", "low", m)
    high = rd.vector(action, "action", "high", m)
    if not np.all(low < high):
        raise rd.fail("action.low", "must be below action.high in every component")
    period = rd.number(data, "", "control_period", lambda x: x > 0, "a period > 0 s")
    time_limit = rd.number(
        data, "", "time_limit", lambda x: x >= period, "a time >= control_period"
    )
    discount = rd.number(data, "", "discount", lambda x: 0 < x <= 1, "a number in (0, 1]")

    termination = None
    if "termination" in data:
        t = rd.table(data, "termination", {"state_index", "low", "high", "reward"})
        lo, hi = rd.number(t, "termination", "low"), rd.number(t, "termination", "high")
        if not lo < hi:
            raise rd.fail("termination.low", "must be below termination.high")
        termination = Termination(
            rd.indices(t, "termination", "state_index", n), lo, hi,
            rd.number(t, "termination", "reward"),
        )  # fmt: skip
    success = None
    if "success" in data:
        s = rd.table(data, "success", {"state_index", "tolerance", "hold_time"})
        success = Success(
            rd.indices(s, "success", "state_index", n),
            rd.number(s, "success", "tolerance", lambda x: x > 0, "a tolerance > 0"),
            rd.number(s, "success", "hold_time", lambda x: x >= 0, "a time >= 0 s"),
        )

    variants = {}
    for vname, v in rd.table(data, "variants", set(data.get("variants", {})), False).items():
        where = f"variants.{vname}"
        if not isinstance(v, dict):
            raise rd.fail(where, f"expected a table, got {v!r}")
        rd.no_unknown(v, where, {"description", "effects"})
        effects = v.get("effects", {})
        if not isinstance(effects, dict):
            raise rd.fail(f"{where}.effects", f"expected a table, got {effects!r}")
        variants[vname] = Variant(vname, rd.string(v, where, "description", ""), dict(effects))
    variants.setdefault("nominal", Variant("nominal", "the model as written"))

    agents = data.get("agents", {})
    if not isinstance(agents, dict) or not all(isinstance(t, dict) for t in agents.values()):
        raise rd.fail("agents", 'expected tables [agents."*"] and [agents.NAME]')

    nonneg = (lambda a: a >= 0), "finite numbers >= 0"
    return TaskSpec(
        name=rd.string(data, "", "name"),
        description=rd.string(data, "", "description", ""),
        source=rd.string(data, "", "source", ""),
        model=model,
        domain=rd.string(data, "", "domain"),
        control_period=period,
        time_limit=time_limit,
        discount=discount,
        state_names=names,
        state_units=rd.strings(state, "state", "units", n),
        periodic=rd.flags(state, "state", "periodic", n),
        observation_limit=rd.vector(
            state,
            "state",
            "observation_limit",
            n,
            lambda a: a > 0,
            "limits > 0 (inf: none)",
            default=[math.inf] * n,
            finite=False,
        ),  # fmt: skip
        initial_states=np.array(rows),
        action_names=action_names,
        action_units=rd.strings(action, "action", "units", m),
        action_low=low,
        action_high=high,
        reward_Q=rd.vector(reward, "reward", "Q", n, *nonneg),
        reward_P=rd.vector(reward, "reward", "P", m, *nonneg),
        termination=termination,
        success=success,
        variants=variants,
        agent_defaults={k: dict(t) for k, t in agents.items()},
    )


def task_names() -> list[str]:
    """The built-in tasks (``tasks/*.toml``)."""
    return sorted(p.stem for p in tasks_dir().glob("*.toml"))


def is_task_path(name: str) -> bool:
    """True if ``name`` names a task file rather than a built-in task."""
    return name.endswith(".toml") or "/" in name or "\\" in name


def load_spec(name: str | Path) -> TaskSpec:
    """The validated spec of a built-in task ``name`` or of the task file at a path.

    Beyond the file itself, the named variants and the agent tables are checked too (their
    effects and parameters must exist and their values parse)."""
    name = str(name)
    if is_task_path(name):
        path = Path(name).expanduser().resolve()
        if not path.is_file():
            raise UserError(f"task file {name} not found")
        return _load_file(str(path), path.stat().st_mtime_ns, builtin=False)
    path = tasks_dir() / f"{name}.toml"
    if not path.is_file():
        raise unknown("task", name, task_names())
    return _load_file(str(path), path.stat().st_mtime_ns, builtin=True)


@lru_cache(maxsize=64)
def _load_file(path_text: str, mtime_ns: int, builtin: bool) -> TaskSpec:
    path = Path(path_text)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"task spec {path.name} is not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"cannot read task spec {path}: {exc}") from None
    folder = None if builtin else path.parent
    spec = parse_spec(data, path.name, folder)
    if builtin and spec.name != path.stem:
        raise UserError(f"task spec {path.name}: name: declares {spec.name!r}, not {path.stem!r}")
    spec = _replace_path(spec, None if builtin else path)
    check_spec(spec, path.name)
    return spec


def _replace_path(spec: TaskSpec, path: Path | None) -> TaskSpec:
    from dataclasses import replace

    return replace(spec, path=path)


def check_spec(spec: TaskSpec, origin: str) -> None:
    """What a single file cannot check alone: the domain exists and the model fits it, every
    named variant resolves, and every agent table names a known agent, keys and values."""
    from lrsel.agents.params import task_defaults
    from lrsel.agents.registry import AGENTS, agent_class
    from lrsel.domains import domain_of
    from lrsel.variants import resolve_variant

    def fail(key: str, exc: Exception) -> UserError:
        return UserError(f"task spec {origin}: {key}: {exc}")

    try:
        domain = domain_of(spec.domain)
    except UserError as exc:
        raise fail("domain", exc) from None
    problem = domain.model_problem(spec)
    if problem:
        raise UserError(f"task spec {origin}: model: {spec.model.name} {problem}")
    for vname in spec.variants:
        try:
            resolve_variant(spec, vname)
        except UserError as exc:
            raise fail(f"variants.{vname}", exc) from None
    agent_class("zero")  # loads the registry
    shared = spec.agent_defaults.get("*", {})
    declared_shared = {p.shared or k for cls in AGENTS.values() for k, p in cls.params.items()}
    for key in shared:
        if key not in declared_shared:
            raise fail(f'agents."*".{key}', "no agent declares this task scale")
    for agent, table in spec.agent_defaults.items():
        if agent == "*":
            continue
        if agent not in AGENTS:
            raise fail(f"agents.{agent}", f"unknown agent; accepted: {', '.join(AGENTS)}")
        params = AGENTS[agent].params
        for key in table:
            if key not in params:
                valid = ", ".join(sorted(params))
                raise fail(f"agents.{agent}.{key}", f"agent {agent} has no such parameter; "
                           f"valid keys: {valid}")  # fmt: skip
    for agent, cls in AGENTS.items():
        for key, value in task_defaults(spec, agent, cls.params).items():
            where = f"agents.{agent}.{key}" if key in spec.agent_defaults.get(agent, {}) else (
                f'agents."*".{cls.params[key].shared or key}'
            )  # fmt: skip
            try:
                cls.params[key].convert(key, value, spec)
            except UserError as exc:
                raise fail(where, exc) from None
