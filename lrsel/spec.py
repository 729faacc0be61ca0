"""Task specifications: the TOML files in ``tasks/`` parsed into validated ``TaskSpec``s."""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from functools import cache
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
                value = value.name
            elif isinstance(value, (Termination, Success)):
                value = dict(value.__dict__)
            elif key == "variants":
                value = {
                    k: {"description": v.description, "effects": v.effects}
                    for k, v in value.items()
                }
            out[key] = value
        return out


def _get(table: dict, key: str, where: str):
    if key not in table:
        raise UserError(f"task spec {where}: missing key {key!r}")
    return table[key]


def _floats(values, n: int | None, where: str) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if arr.ndim != 1 or (n is not None and arr.shape[0] != n):
        raise UserError(f"task spec {where}: expected {n} numbers, got {values!r}")
    return arr


def parse_spec(data: dict, origin: str) -> TaskSpec:
    """Validate the parsed TOML ``data`` of one task; ``origin`` names it in error messages."""
    state, action, reward = (_get(data, k, origin) for k in ("state", "action", "reward"))
    names = tuple(_get(state, "names", f"{origin} [state]"))
    n = len(names)
    m = len(_get(action, "names", f"{origin} [action]"))
    initial = np.asarray(_get(state, "initial", f"{origin} [state]"), dtype=float)
    if initial.ndim != 2 or initial.shape[1] != n:
        raise UserError(f"task spec {origin} [state]: initial must be a list of {n}-vectors")
    if _get(reward, "kind", f"{origin} [reward]") != "quadratic":
        raise UserError(f"task spec {origin} [reward]: kind must be 'quadratic'")
    model = models_dir() / _get(data, "model", origin)
    if not model.is_file():
        raise UserError(
            f"task spec {origin}: model file {model.name!r} not found in {model.parent}"
        )
    low = _floats(_get(action, "low", f"{origin} [action]"), m, f"{origin} [action] low")
    high = _floats(_get(action, "high", f"{origin} [action]"), m, f"{origin} [action] high")
    if not np.all(low < high):
        raise UserError(f"task spec {origin} [action]: low must be below high")
    period = float(_get(data, "control_period", origin))
    time_limit = float(_get(data, "time_limit", origin))
    discount = float(_get(data, "discount", origin))
    if not (period > 0 and time_limit >= period and 0 < discount <= 1):
        raise UserError(
            f"task spec {origin}: need control_period > 0, time_limit >= it, 0 < discount <= 1"
        )

    termination = None
    if "termination" in data:
        t = data["termination"]
        termination = Termination(
            tuple(int(i) for i in t["state_index"]),
            float(t["low"]),
            float(t["high"]),
            float(t["reward"]),
        )
    success = None
    if "success" in data:
        s = data["success"]
        success = Success(
            tuple(int(i) for i in s["state_index"]), float(s["tolerance"]), float(s["hold_time"])
        )

    variants = {
        vname: Variant(vname, str(v.get("description", "")), dict(v.get("effects", {})))
        for vname, v in data.get("variants", {}).items()
    }
    variants.setdefault("nominal", Variant("nominal", "the model as written"))
    return TaskSpec(
        name=str(_get(data, "name", origin)),
        description=str(data.get("description", "")),
        source=str(data.get("source", "")),
        model=model,
        domain=str(_get(data, "domain", origin)),
        control_period=period,
        time_limit=time_limit,
        discount=discount,
        state_names=names,
        state_units=tuple(_get(state, "units", f"{origin} [state]")),
        periodic=np.asarray(state.get("periodic", [False] * n), dtype=bool),
        observation_limit=_floats(
            state.get("observation_limit", [math.inf] * n), n, f"{origin} observation_limit"
        ),
        initial_states=initial,
        action_names=tuple(action["names"]),
        action_units=tuple(_get(action, "units", f"{origin} [action]")),
        action_low=low,
        action_high=high,
        reward_Q=_floats(_get(reward, "Q", f"{origin} [reward]"), n, f"{origin} [reward] Q"),
        reward_P=_floats(_get(reward, "P", f"{origin} [reward]"), m, f"{origin} [reward] P"),
        termination=termination,
        success=success,
        variants=variants,
    )


def task_names() -> list[str]:
    return sorted(p.stem for p in tasks_dir().glob("*.toml"))


@cache
def load_spec(name: str) -> TaskSpec:
    """The validated spec of task ``name`` (a file ``tasks/NAME.toml``)."""
    path = tasks_dir() / f"{name}.toml"
    if not path.is_file():
        raise unknown("task", name, task_names())
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"task spec {path.name} is not valid TOML: {exc}") from None
    spec = parse_spec(data, path.name)
    if spec.name != name:
        raise UserError(f"task spec {path.name} declares name {spec.name!r}")
    return spec
