"""The job runner: interrupts, kills, continuing, foreign and stale folders, failures."""

import csv
import errno
import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lrsel.cli import main
from lrsel.errors import RepetitionFailed
from lrsel.experiment import RunConfig, RunObserver
from lrsel.jobs import Job, JobRunner
from lrsel.runs import Run, write_summary

PEND = "pendulum-swingup"
LEARN = ("run", PEND, "--agent", "vgbp-lstd", "--seed", "3", "--quiet")


def cli(*args: str, cwd: Path) -> subprocess.Popen:
    """``lrsel ARGS`` as a user starts it, in its own session (signals reach only it)."""
    return subprocess.Popen(
        [sys.executable, "-m", "lrsel.cli", *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "MUJOCO_GL": "disable"},
        start_new_session=True,
    )


def children(pid: int) -> list[int]:
    """Processes whose parent is ``pid`` (from /proc)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        if ppid == pid:
            found.append(int(stat.parent.name))
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"  # a zombie has ended (its parent, or init, has not reaped it yet)


def wait_for(condition, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.05)


def workers_of(proc: subprocess.Popen, n: int) -> list[int]:
    """Wait until ``proc`` has ``n`` worker processes (and the resource tracker)."""
    wait_for(lambda: len(children(proc.pid)) >= n + 1)
    return children(proc.pid)


def curves(folder: Path) -> dict[str, list]:
    """Every repetition's rows without the wall time, and the aggregate."""
    out = {}
    for path in sorted(folder.glob("rep-*.csv")) + [folder / "aggregate.csv"]:
        with open(path) as f:
            rows = list(csv.reader(f))
        if "wall_s" in rows[0]:
            wall = rows[0].index("wall_s")
            rows = [r[:wall] + r[wall + 1 :] for r in rows]
        out[path.name] = rows
    return out


def test_sigint_keeps_finished_repetitions_and_the_rerun_continues_identically(tmp_path):
    args = (*LEARN, "--trials", "15", "--reps", "3", "--workers", "1")
    proc = cli(*args, "--out", "r", cwd=tmp_path)
    wait_for(lambda: (tmp_path / "r" / "rep-000.json").is_file())
    spawned = children(proc.pid)
    proc.send_signal(signal.SIGINT)
    t0 = time.monotonic()
    _, err = proc.communicate(timeout=10)
    assert time.monotonic() - t0 < 10
    assert proc.returncode == 130, err
    wait_for(lambda: not [p for p in spawned if alive(p)], timeout=2)  # the resource tracker
    assert "Traceback" not in err
    (line,) = [x for x in err.splitlines() if "stopped" in x]
    assert "interrupted (SIGINT)" in line and "finished and kept in r" in line
    kept = sorted(p.name for p in (tmp_path / "r").glob("rep-*.json"))
    assert kept[0] == "rep-000.json" and len(kept) < 3
    first = (tmp_path / "r" / "rep-000.csv").stat().st_mtime_ns

    command = shlex.split(line.split("continue with: ")[1])
    assert command == ["lrsel", *args, "--out", "r"]
    again = subprocess.run(
        [sys.executable, "-m", "lrsel.cli", *command[1:]], cwd=tmp_path, capture_output=True
    )
    assert again.returncode == 0, again.stderr
    assert (tmp_path / "r" / "rep-000.csv").stat().st_mtime_ns == first  # not rewritten
    whole = subprocess.run(
        [sys.executable, "-m", "lrsel.cli", *args[:-2], "--workers", "2", "--out", "whole"],
        cwd=tmp_path,
        capture_output=True,
    )
    assert whole.returncode == 0, whole.stderr
    assert curves(tmp_path / "r") == curves(tmp_path / "whole")
    assert (tmp_path / "r" / "summary.json").read_text() == (
        tmp_path / "whole" / "summary.json"
    ).read_text()


@pytest.mark.parametrize("signals", [[signal.SIGTERM], [signal.SIGINT, signal.SIGINT]])
def test_sigterm_or_a_second_sigint_stops_at_once_and_leaves_no_process(tmp_path, signals):
    proc = cli(
        *LEARN, "--trials", "500", "--reps", "4", "--workers", "2", "--out", "r", cwd=tmp_path
    )
    spawned = workers_of(proc, 2)
    time.sleep(1.0)  # the workers are computing
    for s in signals:
        proc.send_signal(s)
        time.sleep(0.05)
    _, err = proc.communicate(timeout=10)
    assert proc.returncode == 128 + signals[0]
    assert "Traceback" not in err, err
    wait_for(lambda: not [p for p in spawned if alive(p)], timeout=5)


def test_workers_end_by_themselves_when_the_main_process_is_killed(tmp_path):
    proc = cli(
        *LEARN, "--trials", "500", "--reps", "4", "--workers", "2", "--out", "r", cwd=tmp_path
    )
    spawned = workers_of(proc, 2)
    time.sleep(1.0)
    proc.kill()
    proc.communicate(timeout=10)
    wait_for(lambda: not [p for p in spawned if alive(p)], timeout=10)


def run_cli(capsys, *args: str) -> tuple[int, list[str]]:
    code = main(list(args))
    return code, capsys.readouterr().err.strip().splitlines()


def random_run(out, reps: int, *extra: str, trials: int = 2) -> list[str]:
    return ["run", PEND, "--agent", "random", "--trials", str(trials), "--reps", str(reps),
            "--workers", "2", "--quiet", "--out", str(out), *extra]  # fmt: skip


def test_a_folder_of_another_configuration_is_refused(tmp_path, capsys):
    out = tmp_path / "r"
    assert run_cli(capsys, *random_run(out, 2))[0] == 0
    before = {p: p.read_bytes() for p in out.iterdir()}
    for args, differs in [
        (random_run(out, 2, "--seed", "1"), "seed"),
        (random_run(out, 2, trials=3), "trials"),
        (random_run(out, 2, "--variant", "friction"), "model_sha256, variant.effects.friction"),
        (random_run(out, 2, "--agent", "zero"), "agent.name"),
    ]:
        code, err = run_cli(capsys, *args)
        assert code == 2 and len(err) == 1, err
        assert f"holds another configuration (differs in: {differs}" in err[0]
    assert {p: p.read_bytes() for p in out.iterdir()} == before


def test_stale_repetitions_are_run_again_and_never_aggregated(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    assert run_cli(capsys, *random_run(a, 3, "--seed", "5"))[0] == 0
    assert run_cli(capsys, *random_run(b, 2))[0] == 0
    own = curves(b)
    for suffix in (".csv", ".json"):  # another configuration's files, where b's belong
        for rep in ("rep-001", "rep-002"):
            shutil.copy(a / f"{rep}{suffix}", b / f"{rep}{suffix}")
    code, err = run_cli(capsys, *random_run(b, 2))
    assert code == 0
    assert any("rep-001 holds files of another configuration" in line for line in err)
    assert curves(b)["aggregate.csv"] == own["aggregate.csv"]
    assert curves(b)["rep-001.csv"] == own["rep-001.csv"]
    assert json.loads((b / "summary.json").read_text())["repetitions"] == [0, 1]

    # Fewer repetitions: only rep 0 counts. More: rep 2 (stale) is run again as b's own.
    assert run_cli(capsys, *random_run(b, 1))[0] == 0
    summary = json.loads((b / "summary.json").read_text())
    with open(b / "rep-000.csv") as f:
        returns = [float(r["return"]) for r in csv.DictReader(f)]
    assert summary["reps"] == 1 and summary["final_return"] == returns[-1]
    assert run_cli(capsys, *random_run(b, 3))[0] == 0
    fingerprint = json.loads((b / "run.json").read_text())["fingerprint"]
    assert json.loads((b / "rep-002.json").read_text())["fingerprint"] == fingerprint
    assert curves(b)["rep-002.csv"] != curves(a)["rep-002.csv"]
    assert json.loads((b / "summary.json").read_text())["repetitions"] == [0, 1, 2]
    umask = os.umask(0)
    os.umask(umask)
    assert {p.stat().st_mode & 0o777 for p in b.iterdir()} == {0o666 & ~umask}


def test_the_issue_mismatch_folder_with_another_seed_and_fewer_repetitions(tmp_path, capsys):
    common = ("mismatch", PEND, "--agent", "random", "--trials", "2", "--eval", "setup",
              "--eval-trials", "1", "--no-relearn", "--workers", "2", "--quiet",
              "--out")  # fmt: skip
    out = tmp_path / "m"
    assert run_cli(capsys, *common, str(out), "--reps", "3")[0] == 0
    code, err = run_cli(capsys, *common, str(out), "--reps", "2", "--seed", "4")
    assert code == 2 and len(err) == 1 and "differs in: seed" in err[0]
    code, err = run_cli(capsys, *common, str(out), "--reps", "2")
    assert code == 0 and any("nothing to run" in line for line in err)
    with open(out / "mismatch.csv") as f:
        rows = {r["variant"]: r for r in csv.DictReader(f)}
    means = []
    for rep in range(2):  # rep-002 exists but is not aggregated
        with open(out / "random" / "transfer" / "setup" / f"rep-{rep:03d}.csv") as f:
            means.append(np.mean([float(r["return"]) for r in csv.DictReader(f)]))
    assert float(rows["setup"]["transfer_mean"]) == pytest.approx(np.mean(means), rel=1e-12)
    assert json.loads((out / "random" / "train" / "summary.json").read_text())["reps"] == 2


def test_physics_blow_up_stops_the_repetition_with_one_line_naming_the_effect(tmp_path):
    # 1 N m s of extra damping on the 1.9e-4 kg m^2 pendulum: a time constant of 0.2 ms,
    # far beyond what RK4 at 5 ms can integrate.
    args = ("run", PEND, "--agent", "zero", "--trials", "2", "--reps", "2", "--quiet")
    done = subprocess.run(
        [sys.executable, "-m", "lrsel.cli", *args, "--variant", "damping=1", "--out", "r"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 1 and "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    for rep in (0, 1):
        (line,) = [x for x in lines if f"repetition {rep}, trial 1, step" in x]
        assert "the physics became unstable (MuJoCo mjWARN_BADQACC)" in line
        assert "likely cause: effect damping=1 (viscous damping" in line
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert [f["rep"] for f in summary["failed_repetitions"]] == [0, 1]
    assert summary["repetitions"] == [] and len(lines) == 3


def test_a_diverging_critic_names_the_parameter(tmp_path):
    args = ("run", PEND, "--agent", "vgbp-td", "--set", "alpha=1e9", "--trials", "3", "--quiet")
    done = subprocess.run(
        [sys.executable, "-m", "lrsel.cli", *args, "--out", "r"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 1 and "Traceback" not in done.stderr
    (line,) = [x for x in done.stderr.splitlines() if "repetition 0" in x]
    assert "the agent's action is [nan]" in line and "critic" in line
    assert "likely cause: --set alpha=1e+09 (critic learning rate" in line


class FailInRepOne(RunObserver):
    """Makes repetition 1 fail as a diverging agent would, after its first trial."""

    def start(self, config, rep, env, agent) -> None:
        self.rep = rep

    def end_trial(self, record, env, agent) -> None:
        if self.rep == 1:
            raise RepetitionFailed(f"repetition 1, trial {record.trial}, step 3: test failure")


def test_one_failed_repetition_leaves_the_others_finished(tmp_path):
    run = Run(RunConfig(PEND, "random", {}, trials=2, reps=3, seed=1), tmp_path / "r")
    jobs = [Job(run, r, FailInRepOne) for r in range(3)]
    outcome = JobRunner(workers=2, progress=False).run(jobs)
    assert outcome.finished == 2 and list(outcome.failures) == [(str(run.out), 1)]
    summary = write_summary(run)
    assert summary["repetitions"] == [0, 2] and summary["reps"] == 2
    assert summary["failed_repetitions"] == [
        {"rep": 1, "error": "repetition 1, trial 0, step 3: test failure"}
    ]
    # The same jobs again: only the failed one runs (and fails again).
    again = JobRunner(workers=1, progress=False).run(jobs)
    assert again.skipped == 2 and list(again.failures) == [(str(run.out), 1)]


def test_a_full_disk_stops_the_run_in_one_line_and_keeps_what_was_written(
    tmp_path, capsys, monkeypatch
):
    import lrsel.runs

    write_csv = lrsel.runs.write_csv

    def full_after_rep_0(path, header, rows):
        if Path(path).name == "rep-001.csv":
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        write_csv(path, header, rows)

    monkeypatch.setattr(lrsel.runs, "write_csv", full_after_rep_0)
    out = tmp_path / "r"
    args = ["run", PEND, "--agent", "zero", "--trials", "1", "--reps", "2", "--workers", "1"]
    code, err = run_cli(capsys, *args, "--quiet", "--out", str(out))
    assert code == 1 and len(err) == 1, err
    assert f"stopped: cannot write {out}/rep-001.csv: No space left on device" in err[0]
    assert "1 of 2 repetitions are finished and kept" in err[0]
    assert (out / "rep-000.json").is_file() and not (out / "rep-001.json").exists()


def test_a_neutral_parameter_at_its_default_stays_out_of_the_fingerprint(tmp_path):
    from lrsel.agents import agent_class
    from lrsel.runs import digest
    from lrsel.spec import load_spec

    declared = agent_class("vac-lstd").params
    assert declared["q_w"].neutral and not declared["q"].neutral
    params = agent_class("vac-lstd").resolve_params(load_spec(PEND), {})
    run = Run(RunConfig(PEND, "vac-lstd", params, trials=1), tmp_path / "a")
    # a folder written before q_w existed recorded the same configuration without it
    before = dict(run.configuration)
    before["agent"] = {
        "name": "vac-lstd",
        "params": {k: v for k, v in before["agent"]["params"].items() if k != "q_w"},
    }
    assert "q_w" in run.configuration["agent"]["params"]  # still recorded in full
    assert run.fingerprint == digest(before)
    # away from its default it is part of what determines the results
    other = Run(RunConfig(PEND, "vac-lstd", {**params, "q_w": 100.0}, trials=1), tmp_path / "b")
    tuned = Run(RunConfig(PEND, "vac-lstd", {**params, "q": 0.01}, trials=1), tmp_path / "c")
    assert len({run.fingerprint, other.fingerprint, tuned.fingerprint}) == 3
