"""Validate before working: bad input is one line, exit 2, nothing written, no traceback;
every accepted control period runs; files honour the umask; damaged runs are reported."""

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lrsel
from lrsel.cli import main
from lrsel.errors import UserError
from lrsel.experiment import RunConfig, run_repetition
from lrsel.records import atomic_write_text
from lrsel.spec import load_spec

PEND, ARM = "pendulum-swingup", "arm-regulator"
RUN = ["run", PEND, "--agent", "zero", "--trials", "1", "--quiet"]
MISMATCH = ["mismatch", PEND, "--agent", "zero", "--reps", "2", "--trials", "1", "--quiet"]
# /sys refuses new entries even to root, whatever its permission bits say.
UNWRITABLE = "/sys/lrsel-cannot-write-here"

BAD = [
    (RUN + ["--workers", "0"], "--workers must be at least 1, got 0"),
    (RUN + ["--seed", "-1"], "--seed must be at least 0, got -1"),
    (RUN + ["--reps", "0"], "--reps must be at least 1"),
    (RUN + ["--variant", "control_period=0.0651"], "not a multiple of the 0.005 s time step"),
    (RUN + ["--variant", "control_period=0.001"], "(e.g. 0.005)"),
    (RUN + ["--variant", "control_period=10"], "at most the 3 s trial"),
    (RUN + ["--variant", "delay=1e9"], "delay must be shorter than a trial (100 control steps"),
    (RUN + ["--variant", "delay=100"], "delay must be shorter than a trial"),
    (RUN + ["--variant", "mass=1e308x"], "mass needs a scale factor in [0.001, 1000]"),
    (RUN + ["--variant", "damping=1e300x"], "damping needs a scale factor in [0.001, 1000]"),
    (
        RUN + ["--variant", "friction=2000"],
        "friction needs an added amount (SI units) in [0, 1000]",
    ),
    (RUN + ["--variant", "noise=1e200"], "noise needs a standard deviation in [0, 1000]"),
    (RUN + ["--variant", "quantisation=400deg"], "quantisation needs an angle (rad)"),
    (RUN + ["--variant", "setup,fault_length=500"], "fault_length must be shorter than a trial"),
    (["run", ARM, "--agent", "zero", "--variant", "backlash=4"], "backlash needs an angle"),
    (RUN + ["--out", UNWRITABLE], "cannot write to /sys/lrsel-cannot-write-here"),
    (RUN + ["--out", "{tmp}/a-file/r"], "is not a folder"),
    (RUN + ["--out", "{tmp}/a-file"], "is a file, not a folder"),
    (RUN + ["--rerun", "{tmp}/old.rrd"], "exists; add --force to overwrite it"),
    (MISMATCH + ["--eval", "setup,control_period=0.0033"], "not a multiple of the 0.005 s"),
    (MISMATCH + ["--scan", "delay=0,1e9"], "delay must be shorter than a trial"),
    (MISMATCH + ["--scan", "mass=1x,1e308x"], "mass needs a scale factor"),
    (MISMATCH + ["--workers", "0"], "--workers must be at least 1"),
    (MISMATCH + ["--seed", "-1"], "--seed must be at least 0"),
    (MISMATCH + ["--eval-trials", "0"], "--eval-trials must be at least 1"),
    (MISMATCH + ["--out", UNWRITABLE], "cannot write to /sys/lrsel-cannot-write-here"),
]


@pytest.mark.parametrize("args, message", BAD, ids=[" ".join(a[3:]) or a[0] for a, _ in BAD])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(
    tmp_path, capsys, monkeypatch, args, message
):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "a-file").write_text("")
    (tmp_path / "old.rrd").write_bytes(b"an earlier recording")
    before = sorted(tmp_path.rglob("*"))
    code = main([a.replace("{tmp}", str(tmp_path)) for a in args])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0], err
    assert sorted(tmp_path.rglob("*")) == before  # no runs/ folder, no output folder
    assert (tmp_path / "old.rrd").read_bytes() == b"an earlier recording"
    assert not Path(UNWRITABLE).exists()


def test_bad_input_in_a_real_process_has_no_traceback(tmp_path):
    for args, message in (BAD[0], BAD[6]):
        done = subprocess.run(
            [sys.executable, "-m", "lrsel.cli", *args], cwd=tmp_path, capture_output=True, text=True
        )
        assert done.returncode == 2 and "Traceback" not in done.stderr
        assert done.stderr.count("\n") == 1 and message in done.stderr
    assert list(tmp_path.iterdir()) == []


def test_rerun_force_overwrites_an_existing_recording(tmp_path, capsys):
    rrd = tmp_path / "old.rrd"
    rrd.write_bytes(b"an earlier recording")
    code = main([*RUN, "--out", str(tmp_path / "r"), "--rerun", str(rrd), "--force"])
    assert code == 0 and rrd.read_bytes()[:4] == b"RRF2"  # a rerun recording now


def periods(dt: float, most: int):
    """Control periods: multiples of the time step (as typed, or off by rounding), and
    arbitrary numbers (mostly refused)."""
    multiples = st.integers(1, most).map(lambda k: k * dt)
    typed = st.integers(1, most).map(lambda k: float(f"{k * dt:.6g}"))
    nudged = st.tuples(multiples, st.floats(-1e-12, 1e-12)).map(lambda p: p[0] * (1 + p[1]))
    return st.one_of(multiples, typed, nudged, st.floats(1e-4, 2 * dt * most))


def trial_runs_at(task: str, period: float) -> None:
    variant = f"control_period={period!r}"
    try:
        env = lrsel.load(task, variant, seed=0)  # what validation does
    except UserError:
        return
    (row,) = run_repetition(RunConfig(task, "zero", {}, variant, trials=1), 0)
    steps, limit, p = row[3], load_spec(task).time_limit, env.control_timestep()
    assert steps * p >= limit * (1 - 1e-9) and (steps - 1) * p < limit * (1 - 1e-9)
    assert math.isfinite(row[1])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(period=periods(0.005, 600))
def test_every_accepted_pendulum_control_period_runs_a_trial(period):
    trial_runs_at(PEND, period)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(period=periods(0.001, 10000))
def test_every_accepted_arm_control_period_runs_a_trial(period):
    trial_runs_at(ARM, period)


@pytest.mark.parametrize(
    "task, period",
    [(PEND, 0.065), (ARM, 0.003), (ARM, 2.5), (ARM, 10.0), (ARM, 0.0009999999999998127),
     (ARM, 9.9999999999)],
)  # fmt: skip
def test_the_periods_that_crashed_run(task, period):
    trial_runs_at(task, period)
    lrsel.load(task, f"control_period={period}")  # accepted


@pytest.mark.parametrize("umask", [0o022, 0o027, 0o002])
def test_files_honour_the_umask(tmp_path, umask):
    old = os.umask(umask)
    try:
        atomic_write_text(tmp_path / "f.txt", "x")
    finally:
        os.umask(old)
    assert (tmp_path / "f.txt").stat().st_mode & 0o777 == 0o666 & ~umask


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("plot") / "r"
    args = ["run", PEND, "--agent", "random", "--trials", "3", "--reps", "2", "--quiet"]
    assert main([*args, "--out", str(out)]) == 0
    return out


def damage(folder: Path, name: str, how) -> Path:
    """A copy of ``folder`` with file ``name`` replaced by ``how(its text)``."""
    copy = folder.parent / f"{folder.name}-{name}-{len(list(folder.parent.iterdir()))}"
    copy.mkdir()
    for f in folder.iterdir():
        (copy / f.name).write_bytes(f.read_bytes())
    (copy / name).write_text(how((folder / name).read_text()))
    return copy


@pytest.mark.parametrize(
    "name, how, message",
    [
        ("rep-001.csv", lambda t: t[: len(t) // 2], "rep-001.csv is damaged"),
        ("rep-000.csv", lambda t: "", "rep-000.csv is damaged"),
        ("summary.json", lambda t: t[:40], "summary.json is damaged (JSONDecodeError"),
        ("summary.json", lambda t: "[1, 2]", "summary.json is damaged (no task"),
    ],
)
def test_plot_reports_a_damaged_run_in_one_line(run_folder, capsys, name, how, message):
    folder = damage(run_folder, name, how)
    fig = folder.parent / "fig.png"
    code = main(["plot", str(folder), "--out", str(fig)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0], err
    assert not fig.exists()


@pytest.mark.parametrize(
    "out, message",
    [
        (f"{UNWRITABLE}/fig.png", "cannot write to"),
        ("{tmp}/fig.xyz", "Format 'xyz' is not supported"),
    ],
)
def test_plot_reports_an_unusable_figure_file_in_one_line(run_folder, capsys, out, message):
    out = out.replace("{tmp}", str(run_folder.parent))
    code = main(["plot", str(run_folder), "--out", out])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0], err
    assert not Path(out).exists()
    assert main(["plot", str(run_folder), "--out", str(run_folder.parent / "ok.png")]) == 0
