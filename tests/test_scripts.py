"""The benchmark scripts' command lines: what ``--help`` says and how bad input is refused."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPTS = sorted((Path(__file__).parents[1] / "scripts").glob("*.py"))


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_help_summary_is_a_whole_sentence(script: Path) -> None:
    """argparse shows the docstring's first line as the description: it must not stop
    mid-sentence."""
    first = ast.get_docstring(ast.parse(script.read_text())).splitlines()[0]
    assert first.endswith("."), first


def _run(script: str, *args: str) -> subprocess.CompletedProcess:
    path = Path(__file__).parents[1] / "scripts" / script
    return subprocess.run(
        [sys.executable, str(path), *args], capture_output=True, text=True, timeout=120
    )


# (script, arguments, names the one-line message must contain); nothing is measured first,
# so standard output stays empty (the scripts print a header or a warm-up line first)
BAD_INPUT = [
    ("bench_agents.py", ["--sections", "agents,fast"], ["fast", "lstd2401"]),
    ("bench_agents.py", ["--agents", "sac,bogus"], ["bogus", "vgbp-lstd"]),
    ("bench_agents.py", ["--agents", "sac:critic"], ["sac:critic", "key=value"]),
    ("bench_agents.py", ["--agents", "sac:critic=nope"], ["nope", "lstd"]),
    ("bench_agents.py", ["--trials", "1"], ["--trials"]),
    ("bench_floors.py", ["--agents", "mlac,bogus"], ["bogus", "vgbp-llr"]),
    ("bench_floors.py", ["--trials", "0"], ["--trials"]),
    ("bench_llr_canonical.py", ["--agents", "vgbp-td,sac"], ["sac", "vgbp-llr"]),
    ("bench_llr_canonical.py", ["--rounds", "0"], ["--rounds"]),
    ("bench_llr_canonical.py", ["--curve-trials", "0"], ["--curve-trials"]),
    ("block_split.py", ["pendulum-swingup", "vgbp-td", "--rounds", "0"], ["--rounds"]),
    ("block_split.py", ["pendulum-swingup", "vgbp-td", "alpha"], ["key=value", "alpha"]),
    ("block_split.py", ["pendulum-swingup", "bogus"], ["bogus", "vgbp-llr"]),
    ("bench_next_state.py", ["--cases", "pendulum-swingup:sac"], ["sac", "action_form"]),
    ("bench_next_state.py", ["--cases", "pendulum-swingup"], ["pendulum-swingup", "TASK:AGENT"]),
    ("bench_next_state.py", ["--cases", "bogus:vgbp-td"], ["bogus", "arm-regulator"]),
    ("bench_next_state.py", ["--calls", "0"], ["--calls"]),
]


@pytest.mark.parametrize(("script", "args", "names"), BAD_INPUT)
def test_script_refuses_bad_input_in_one_line_before_running(
    script: str, args: list[str], names: list[str]
):
    proc = _run(script, *args)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert all(n in proc.stderr for n in names), proc.stderr


def test_block_split_replay_returns_the_loops_actions():
    """--replay times the agent without the environment only if the replayed agent chose the
    actions of the loop (it exits with an error otherwise)."""
    proc = _run("block_split.py", "pendulum-swingup", "sac", "--trials", "3", "--replay",
                "--rounds", "1")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "the replay's actions equal the loop's" in proc.stdout
    found = re.search(r"whole loop ([\d.]+), of which the agent ([\d.]+).*alone ([\d.]+):",
                      proc.stdout, re.S)  # fmt: skip
    whole, inside, alone = map(float, found.groups())
    assert 0 < alone and 0 < inside < whole


def test_bench_next_state_times_the_recorded_searches():
    """Each search evaluates the objective on its candidate batch and the gradient at least
    once, so both counts per search are at least 1."""
    proc = _run("bench_next_state.py", "--cases", "pendulum-swingup:vgbp-td", "--trials", "2",
                "--calls", "30", "--rounds", "1")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    task, agent, searches, us, values, gradients = proc.stdout.splitlines()[1].split()
    assert (task, agent, int(searches)) == ("pendulum-swingup", "vgbp-td", 30)
    assert float(us) > 0 and float(values) >= 1 and float(gradients) >= 1


def test_curves_compare_says_when_the_recordings_used_other_cpu_kernels(tmp_path: Path):
    """Recordings made with other NumPy SIMD loops round differently; compare says so before
    the cases, and two recordings of one tree on one machine are identical (exit 0)."""
    import numpy as np

    found = np.show_config(mode="dicts")["SIMD Extensions"]["found"]
    assert found, "NumPy dispatches to AVX2 at least on the machines lrsel targets"
    other = {"NPY_DISABLE_CPU_FEATURES": found[-1]}
    small = ["--cases", "zero,sac", "--trials-pendulum", "2", "--trials-arm", "1"]
    for name, env in (("a", {}), ("b", {}), ("other", other)):
        proc = subprocess.run(
            [sys.executable, str(Path(__file__).parents[1] / "scripts" / "curves.py"),
             "record", str(tmp_path / name), *small],
            capture_output=True, text=True, timeout=300, env={**os.environ, **env},
        )  # fmt: skip
        assert proc.returncode == 0, proc.stderr
    same = _run("curves.py", "compare", str(tmp_path / "a"), str(tmp_path / "b"))
    assert same.returncode == 0, same.stdout
    lines = same.stdout.splitlines()
    assert len(lines) == 4 and all(" identical (" in line for line in lines), same.stdout
    mixed = _run("curves.py", "compare", str(tmp_path / "a"), str(tmp_path / "other"))
    first = mixed.stdout.splitlines()[0]
    assert first.startswith("recorded with other CPU kernels ("), mixed.stdout
    assert "numpy_simd" in first and found[-1] in first, first
    assert len(mixed.stdout.splitlines()) == 5, mixed.stdout  # and one line per case
    (tmp_path / "other" / "machine.json").unlink()  # as recorded by an older curves.py
    older = _run("curves.py", "compare", str(tmp_path / "a"), str(tmp_path / "other"))
    assert older.stdout.startswith(f"no machine.json in {tmp_path / 'other'} "), older.stdout
