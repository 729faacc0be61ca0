"""Typed agent parameters: conversion, limits, resolution order and what a run records."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lrsel.agents import agent_class
from lrsel.agents.params import Bool, Choice, Float, Floats, Int, Ints, ParamError, resolve
from lrsel.errors import UserError
from lrsel.spec import load_spec

PENDULUM = "pendulum-swingup"


def lrsel_cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "lrsel.cli", *args], cwd=cwd, capture_output=True, text=True,
        env={**os.environ, "MUJOCO_GL": "disable"}, timeout=300,
    )  # fmt: skip


@pytest.mark.parametrize(
    "param,value,expected",
    [
        (Int(1, "n", minimum=1), "3", 3),
        (Int(1, "n"), 4.0, 4),  # an integral float is that integer
        (Int(1, "n"), np.int64(7), 7),
        (Float(0.1, "x"), "1e-3", 1e-3),
        (Float(0.1, "x"), 2, 2.0),
        (Bool(False, "b"), "on", True),
        (Bool(False, "b"), False, False),
        (Choice("a", "c", ("a", "b")), "b", "b"),
        (Ints([1], "v", length=2), "10,10", [10, 10]),
        (Ints([1], "v"), "[3, 4]", [3, 4]),
        (Ints([1], "v"), (5, 6), [5, 6]),
        (Floats([1.0], "v"), np.array([0.5, 2.0]), [0.5, 2.0]),
        (Floats([1.0], "v"), "1,2", [1.0, 2.0]),
    ],
)
def test_values_convert_to_exactly_the_declared_type(param, value, expected):
    out = param.convert("k", value)
    assert out == expected
    assert type(out) is type(expected)
    if isinstance(out, list):
        assert all(type(x) is type(y) for x, y in zip(out, expected, strict=True))


@pytest.mark.parametrize(
    "param,value,accepted",
    [
        (Int(1, "n"), 2.5, "an integer"),
        (Int(1, "n"), "2.5", "an integer"),
        (Int(1, "n"), True, "an integer"),
        (Ints([1], "v", length=2), "2.9,2.9", "each an integer"),
        (Ints([1], "v", length=2), [10, 10, 10], "2 values"),
        (Float(0.1, "x"), "nan", "a finite number"),
        (Float(0.1, "x"), float("inf"), "a finite number"),
        (Float(0.1, "x", 0.0, above=True), 0.0, "> 0"),
        (Float(0.1, "x", 0.0, 1.0), 1.5, "<= 1"),
        (Choice("a", "c", ("a", "b")), "z", "one of a, b"),
        (Bool(False, "b"), "maybe", "true or false"),
        (Floats([1.0], "v"), "", "a list of values"),
        (Floats([1.0], "v"), [1.0, float("nan")], "a finite number"),
    ],
)
def test_bad_values_are_one_line_errors_naming_key_and_accepted(param, value, accepted):
    with pytest.raises(ParamError) as exc:
        param.convert("thekey", value)
    message = str(exc.value)
    assert "\n" not in message and message.startswith("parameter thekey=") and accepted in message


def test_resolution_order_and_task_scales():
    spec = load_spec(PENDULUM)
    params = {
        "sigma": Float(..., "task scale", shared="sigma"),
        "lam": Float(0.9, "declared"),
        "q": Float(1.0, "declared"),
        "count": Ints(..., "grid", length="state", shared="rbf_count"),
    }
    # the vgbp-lstd table of the pendulum sets lam = 0.3 and q = 0.5
    out = resolve("vgbp-lstd", params, spec, {"q": "0.25"})
    assert out == {"sigma": 1.0, "lam": 0.3, "q": 0.25, "count": [20, 20]}
    assert resolve("some-agent", params, spec)["lam"] == 0.9  # no table: the declaration
    with pytest.raises(UserError, match="has no parameter 'nope'; valid keys"):
        resolve("vgbp-lstd", params, spec, {"nope": 1})
    with pytest.raises(UserError, match="needs extra for task"):
        resolve("x", {**params, "extra": Float(..., "needed")}, spec)
    with pytest.raises(ParamError, match="parameter count=1,2,3: expected 2 values"):
        resolve("x", params, spec, {"count": "1,2,3"})


def test_typed_overrides_build_exactly_what_is_recorded():
    spec = load_spec(PENDULUM)
    cls = agent_class("vgbp-lstd")
    params = cls.resolve_params(spec, {"rbf_count": [10, 10], "solve_every": 2.0, "q": 1})
    assert params["rbf_count"] == [10, 10] and params["solve_every"] == 2
    assert type(params["solve_every"]) is int and type(params["q"]) is float
    agent = cls.build(spec, params, rng=0)
    assert agent.critic.n_features == 100 and agent.critic.block_trials == 2
    with pytest.raises(ParamError, match=r"rbf_count=\[10\.5, 10\]: expected 2 values"):
        cls.resolve_params(spec, {"rbf_count": [10.5, 10]})


def test_grids_that_cannot_fit_in_memory_are_refused_before_allocation():
    spec = load_spec(PENDULUM)
    with pytest.raises(UserError, match=r"rbf_count=\[1000, 1000\] needs about .* GiB"):
        agent_class("vgbp-lstd").resolve_params(spec, {"rbf_count": "1000,1000"})


@pytest.mark.parametrize(
    "setting,message",
    [
        ("solve_every=2.5", "parameter solve_every=2.5: expected an integer >= 1"),
        ("rbf_count=2.9,2.9", "parameter rbf_count=2.9,2.9: expected 2 values"),
        ("q=nan", "parameter q=nan: expected a finite number > 0"),
        ("lam=1.5", "parameter lam=1.5: expected a finite number >= 0 and <= 1"),
        ("action_form=fast", "expected one of first_order, next_state"),
        ("model_scaling=1,1", "expected 3 values (one per state+action component)"),
        ("rbf_count=5000,5000", "needs about"),
    ],
)
def test_cli_parameter_errors_are_one_line_exit_2_and_write_nothing(tmp_path, setting, message):
    out = lrsel_cli(
        "run", PENDULUM, "--agent", "vgbp-lstd", "--set", setting, "--out", "r", cwd=tmp_path
    )
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], out.stderr
    assert not (tmp_path / "r").exists() and not (tmp_path / "runs").exists()


def test_the_run_records_the_values_used(tmp_path):
    out = lrsel_cli(
        "run", PENDULUM, "--agent", "vgbp-td", "--set", "rbf_count=6,5", "--set", "alpha=1e-1",
        "--trials", "1", "--quiet", "--out", "r", cwd=tmp_path,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    record = json.loads((tmp_path / "r" / "rep-000.json").read_text())
    assert record["agent"]["params"]["rbf_count"] == [6, 5]
    assert record["agent"]["params"]["alpha"] == 0.1
