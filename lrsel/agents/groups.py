"""Parameter groups the agents share, and the building blocks made from them.

A group is a dict of ``Param`` declarations (optionally with a name ``prefix`` such as
``critic_`` or ``actor_``, so one agent can hold two); ``make_*`` builds the block from
resolved values. The values that are scales of the task (grid ranges, σ, memory sizes and
input scalings) have no default in code: they come from the task file's ``[agents."*"]``
table under the ``shared`` key shown here.
"""

from __future__ import annotations

import math
from typing import Any

from lrsel.agents.params import Choice, Float, Floats, Int, Ints, Param
from lrsel.features import RbfGrid
from lrsel.process_model import ProcessModel
from lrsel.spec import TaskSpec

__all__ = [
    "exploration_params",
    "llr_params",
    "make_process_model",
    "make_rbf",
    "model_params",
    "predictor_params",
    "rbf_features",
    "rbf_params",
]


def exploration_params(every: int = 1) -> dict[str, Param]:
    """Gaussian exploration noise σ (task scale ``sigma``) added on every ``explore_every``-th
    step of a trial."""
    return {
        "sigma": Float(..., "exploration noise std σ", minimum=0.0, shared="sigma",
                       unit="action units"),
        "explore_every": Int(every, "add exploration noise on every k-th step", minimum=1),
    }  # fmt: skip


def rbf_params(prefix: str = "") -> dict[str, Param]:
    """A normalised RBF grid over the state: centres per component and the centre range."""
    what = prefix.rstrip("_") + " " if prefix else ""
    return {
        f"{prefix}rbf_count": Ints(..., f"{what}RBF centres per state component",
                                   length="state", minimum=2, shared="rbf_count"),
        f"{prefix}rbf_low": Floats(..., f"{what}lowest RBF centre per state component",
                                   length="state", shared="rbf_low", unit="state units"),
        f"{prefix}rbf_high": Floats(..., f"{what}highest RBF centre per state component",
                                    length="state", shared="rbf_high", unit="state units"),
    }  # fmt: skip


def rbf_features(p: dict[str, Any], prefix: str = "") -> int:
    return math.prod(p[f"{prefix}rbf_count"])


def make_rbf(p: dict[str, Any], prefix: str = "") -> RbfGrid:
    """The grid (non-periodic, as the thesis' RBFs: centres at −π and π are two features)."""
    return RbfGrid(p[f"{prefix}rbf_low"], p[f"{prefix}rbf_high"], p[f"{prefix}rbf_count"])


def model_params() -> dict[str, Param]:
    """The LLR process model s' = β_s s + β_a a + β_b (eq 6-29; Tables 6-2, 6-4)."""
    return {
        "model_capacity": Int(..., "process model memory N^P", minimum=1,
                              shared="model_capacity"),
        "model_k": Int(..., "process model neighbours K^P; auto: chosen online (F4)",
                       minimum=1, shared="model_k", auto=True),
        "model_scaling": Floats(..., "process model input scaling diag(W) over [s; a]; "
                                "auto: chosen online (F4)", length="state+action",
                                minimum=0.0, above=True, shared="model_scaling", auto=True),
        "model_k_start": Int(..., "model_k=auto: the first K", minimum=1, shared="model_k"),
        "model_scaling_start": Floats(..., "model_scaling=auto: the first diag(W)",
                                      length="state+action", minimum=0.0, above=True,
                                      shared="model_scaling"),
        "model_replacement": Choice("redundancy", "process model memory replacement rule",
                                    ("redundancy", "oldest")),
    }  # fmt: skip


def make_process_model(task: TaskSpec, p: dict[str, Any]) -> ProcessModel:
    k, w = p["model_k"], p["model_scaling"]
    auto = tuple(name for name, v in (("k", k), ("scaling", w)) if v == "auto")
    return ProcessModel(
        task.state_dim, task.action_dim, p["model_capacity"],
        p["model_k_start"] if k == "auto" else k,
        p["model_scaling_start"] if w == "auto" else w,
        task.periodic, p["model_replacement"], auto=auto, select_every=task.steps_per_trial,
    )  # fmt: skip


def llr_params(prefix: str, capacity: int, k: int) -> dict[str, Param]:
    """An LLR approximator over the state (Table 6-2): memory N, neighbours K and the input
    scaling diag(W) (task scale ``state_scaling``)."""
    what = prefix.rstrip("_")
    return {
        f"{prefix}capacity": Int(capacity, f"{what} memory N", minimum=1),
        f"{prefix}k": Int(k, f"{what} neighbours K", minimum=1),
        f"{prefix}scaling": Floats(..., f"{what} input scaling diag(W) over the state",
                                   length="state", minimum=0.0, above=True,
                                   shared="state_scaling"),
    }  # fmt: skip


def predictor_params() -> dict[str, Param]:
    """The model predictor (``lrsel.predictor``): ``predictor`` (off | model) and
    ``predictor_steps`` d (−1: the variant's declared delay)."""
    return {
        "predictor": Choice(
            "off", "act on the state predicted d steps ahead by the learned model (6-7-1)",
            ("off", "model"),
        ),
        "predictor_steps": Int(
            -1, "steps d the predictor looks ahead; -1: the run variant's declared delay",
            minimum=-1, unit="control steps",
        ),
    }  # fmt: skip


def llr_bytes(capacity: int, dim: int) -> float:
    """Memory of an LLR sample memory: inputs, scaled copy, outputs, scores, distances."""
    return 8.0 * capacity * (2 * dim + 8)
