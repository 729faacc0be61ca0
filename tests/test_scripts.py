"""The benchmark scripts' command lines: what ``--help`` says and how bad input is refused."""

from __future__ import annotations

import ast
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


@pytest.mark.parametrize(
    ("args", "names"),
    [
        (["--sections", "agents,fast"], ["fast", "lstd2401"]),
        (["--agents", "sac,bogus"], ["bogus", "vgbp-lstd"]),
        (["--agents", "sac:critic"], ["sac:critic", "key=value"]),
        (["--agents", "sac:critic=nope"], ["nope", "lstd"]),
        (["--trials", "1"], ["--trials"]),
    ],
)
def test_bench_agents_refuses_bad_input_before_running(args: list[str], names: list[str]):
    proc = _run("bench_agents.py", *args)
    assert proc.returncode == 2
    assert proc.stdout == ""  # nothing measured: the warm-up line would come first
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert all(n in proc.stderr for n in names), proc.stderr


@pytest.mark.parametrize(
    ("args", "names"),
    [(["--agents", "mlac,bogus"], ["bogus", "vgbp-llr"]), (["--trials", "0"], ["--trials"])],
)
def test_bench_floors_refuses_bad_input_before_running(args: list[str], names: list[str]):
    proc = _run("bench_floors.py", *args)
    assert proc.returncode == 2
    assert proc.stdout == ""  # the table's header would come first
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert all(n in proc.stderr for n in names), proc.stderr
