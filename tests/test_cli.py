"""The ``lrsel`` command as a user runs it: real processes, real files."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from lrsel.agents import AGENTS


def lrsel(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "lrsel.cli", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        env={**os.environ, "MUJOCO_GL": "disable"},
        timeout=300,
    )


def rows_without_wall_time(path: Path) -> list[list[str]]:
    with open(path) as f:
        rows = list(csv.reader(f))
    wall = rows[0].index("wall_s")
    return [r[:wall] + r[wall + 1 :] for r in rows]


def test_same_seed_gives_identical_csvs(tmp_path):
    for name in ("a", "b"):
        out = lrsel(
            "run",
            "pendulum-swingup",
            "--agent",
            "random",
            "--trials",
            "3",
            "--reps",
            "2",
            "--seed",
            "7",
            "--out",
            str(tmp_path / name),
            "--quiet",
            cwd=tmp_path,
        )
        assert out.returncode == 0, out.stderr
    for rep in ("rep-000.csv", "rep-001.csv"):
        a, b = (
            rows_without_wall_time(tmp_path / "a" / rep),
            rows_without_wall_time(tmp_path / "b" / rep),
        )
        assert a == b
    header = a[0]
    assert header == [
        "trial", "return", "discounted_return", "steps", "terminated", "success",
        "reached_top", "swings", "actor_updates", "diverged",
        "task", "variant", "agent", "rep", "seed",
    ]  # fmt: skip
    assert [r[0] for r in a[1:]] == ["1", "2", "3"]  # trials are numbered from 1
    # Different repetitions are different random streams.
    assert rows_without_wall_time(tmp_path / "a" / "rep-000.csv") != rows_without_wall_time(
        tmp_path / "a" / "rep-001.csv"
    )


def test_run_writes_resolved_configuration(tmp_path):
    out = lrsel(
        "run",
        "arm-regulator",
        "--agent",
        "zero",
        "--trials",
        "4",
        "--out",
        "r",
        "--quiet",
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr
    config = json.loads((tmp_path / "r" / "rep-000.json").read_text())
    assert config["task"]["name"] == "arm-regulator"
    assert config["task"]["reward_Q"] == [200.0, 1.0, 50.0, 1.0]
    assert config["variant"]["name"] == "nominal"
    assert config["agent"] == {"name": "zero", "params": {}}
    assert config["seed"] == 0
    assert {"mujoco", "dm-control", "numpy", "python"} <= set(config["versions"])
    # the kernels that decide the last bits (lrsel.records.machine_description), per
    # repetition (a folder may be continued on another machine) and for the folder
    run_record = json.loads((tmp_path / "r" / "run.json").read_text())
    for record in (config, run_record):
        assert set(record["machine"]) == {"cpu", "numpy_simd", "blas"}
        assert "openblas" in record["machine"]["blas"]
    with open(tmp_path / "r" / "rep-000.csv") as f:
        rows = list(csv.DictReader(f))
    # The zero policy leaves the arm in its corners: 200 steps of −(200+50) − per step each.
    assert [int(r["steps"]) for r in rows] == [200] * 4
    assert float(rows[0]["return"]) == pytest.approx(-200 * 250.0)


def test_rerunning_a_finished_run_rewrites_no_repetition(tmp_path):
    args = ("run", "pendulum-swingup", "--agent", "zero", "--trials", "1", "--out", "r", "--quiet")
    assert lrsel(*args, cwd=tmp_path).returncode == 0
    files = sorted((tmp_path / "r").glob("rep-*")) + [tmp_path / "r" / "run.json"]
    before = {f: (f.read_bytes(), f.stat().st_mtime_ns) for f in files}
    again = lrsel(*args, cwd=tmp_path)
    assert again.returncode == 0 and "nothing to run" in again.stderr
    assert {f: (f.read_bytes(), f.stat().st_mtime_ns) for f in files} == before


@pytest.mark.parametrize(
    "args, message",
    [
        (
            ("run", "nosuchtask", "--agent", "random"),
            "unknown task 'nosuchtask'; accepted: arm-regulator, pendulum-swingup",
        ),
        (
            ("run", "pendulum-swingup", "--agent", "nosuchagent"),
            "unknown agent 'nosuchagent'; accepted: " + ", ".join(sorted(AGENTS)),
        ),
        (("run", "pendulum-swingup", "--agent", "zero", "--variant", "bogus"), "nominal, setup"),
        (("run", "pendulum-swingup", "--agent", "zero", "--set", "sigma=1"), "valid keys"),
        (("run", "pendulum-swingup", "--agent", "zero", "--trials", "0"), "at least 1"),
        (("run", "pendulum-swingup"), "--agent"),
        (("run", "pendulum-swingup", "--agent", "vgbp-lstd", "--set", "nosuch=1"), "valid keys: "),
        (
            ("run", "pendulum-swingup", "--agent", "vgbp-lstd", "--set", "q=abc"),
            "q=abc: expected a finite number > 0",
        ),
        (("run", "pendulum-swingup", "--agent", "vgbp-lstd", "--set", "q"), "key=value"),
        (
            ("run", "pendulum-swingup", "--agent", "vgbp-lstd", "--set", "action_form=x"),
            "first_order",
        ),
    ],
)
def test_user_errors_are_one_line_with_exit_code_2(tmp_path, args, message):
    out = lrsel(*args, cwd=tmp_path)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], out.stderr
    assert "Traceback" not in out.stderr
    assert not (tmp_path / "runs").exists()


def test_list_shows_tasks_variants_and_agents(tmp_path):
    out = lrsel("list", cwd=tmp_path)
    assert out.returncode == 0
    for word in ("pendulum-swingup", "arm-regulator", "ideal", "zero", "random"):
        assert word in out.stdout


def test_number_of_workers_does_not_change_results(tmp_path):
    common = ("run", "pendulum-swingup", "--agent", "vgbp-lstd", "--trials", "3", "--reps", "4",
              "--seed", "11", "--quiet")  # fmt: skip
    for workers in ("1", "2"):
        out = lrsel(*common, "--workers", workers, "--out", f"w{workers}", cwd=tmp_path)
        assert out.returncode == 0, out.stderr
    for rep in range(4):
        name = f"rep-{rep:03d}.csv"
        assert rows_without_wall_time(tmp_path / "w1" / name) == rows_without_wall_time(
            tmp_path / "w2" / name
        )
    summary = json.loads((tmp_path / "w1" / "summary.json").read_text())
    assert summary["reps"] == 4 and summary["trials"] == 3


def test_plot_draws_several_runs(tmp_path):
    for name in ("a", "b"):
        args = ("run", "pendulum-swingup", "--agent", "random", "--trials", "4", "--reps", "2")
        assert lrsel(*args, "--seed", name == "a" and "1" or "2", "--out", name, "--quiet",
                     cwd=tmp_path).returncode == 0  # fmt: skip
    out = lrsel("plot", "a", "b", "--out", "fig.png", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "fig.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bad = lrsel("plot", "nowhere", "--out", "fig2.png", cwd=tmp_path)
    assert bad.returncode == 2 and "not a run folder" in bad.stderr


def _subcommands() -> list[str]:
    import argparse

    from lrsel.cli import build_parser

    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return sorted(sub.choices)


@pytest.mark.parametrize("command", [[], *([c] for c in _subcommands())])
@pytest.mark.parametrize("flag", ["--help", "-h"])
def test_help_of_every_subcommand_exits_zero(command, flag, capsys):
    from lrsel.cli import main

    with pytest.raises(SystemExit) as exc:
        main([*command, flag])
    assert exc.value.code == 0
    assert "usage: lrsel" in capsys.readouterr().out


@pytest.mark.parametrize("reader", ["head -1", "true"])
def test_piped_list_ends_quietly(tmp_path, reader):
    # `true` exits before lrsel writes anything, so the write surely meets a closed pipe.
    proc = subprocess.run(
        f"{sys.executable} -m lrsel.cli list | {reader}; exit ${{PIPESTATUS[0]}}",
        shell=True, executable="/bin/bash", cwd=tmp_path, capture_output=True, text=True,
        env={**os.environ, "MUJOCO_GL": "disable"}, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0
    assert proc.stderr == ""
