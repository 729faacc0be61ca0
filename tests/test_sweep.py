"""Sweeps: designs, value checks before anything starts, sweep.csv, continuing after a kill,
and the Ray backend against the local one."""

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from concurrent.futures import Future
from pathlib import Path

import numpy as np
import pytest

from lrsel.agents import agent_class
from lrsel.cli import main
from lrsel.jobs import execute
from lrsel.spec import load_spec
from lrsel.sweep import (
    SWEEP_COLUMNS,
    RandomRange,
    Sweep,
    _draw,
    parse_grid,
    plan,
    run_sweep,
    split_values,
)

PEND = "pendulum-swingup"


class InlineBackend:
    """Runs each job in this process at submit (the tests' stand-in for a pool)."""

    capacity = 1

    def __init__(self) -> None:
        self.trials = 0
        self.submitted = 0

    def _tick(self) -> None:
        self.trials += 1

    def submit(self, job, trained_agent):
        self.submitted += 1
        future = Future()
        try:
            future.set_result(execute(job, trained_agent, self._tick))
        except Exception as exc:  # noqa: BLE001 - the runner reports it
            future.set_exception(exc)
        return future

    def trials_done(self) -> int:
        n, self.trials = self.trials, 0
        return n

    def stop(self) -> None: ...

    def kill(self) -> None: ...

    def close(self) -> None: ...


def rows_without_wall(path: Path) -> list[list[str]]:
    with open(path) as f:
        rows = list(csv.reader(f))
    wall = rows[0].index("wall_s")
    return [r[:wall] + r[wall + 1 :] for r in rows]


def rep_curves(out: Path) -> dict[str, list]:
    """Every repetition file of a sweep folder, by path relative to it, without wall times."""
    return {
        str(p.relative_to(out)): rows_without_wall(p) for p in sorted(out.glob("*/*/rep-*.csv"))
    }


# -- designs ------------------------------------------------------------------------------
def test_split_values_keeps_bracketed_vectors_together():
    assert split_values("1,2.5, 3") == ["1", "2.5", "3"]
    assert split_values("[1,0.1,1],[1,0.2,1]") == ["[1,0.1,1]", "[1,0.2,1]"]
    assert parse_grid("model_scaling=[1,0.1,1],[1,0.2,1]") == (
        "model_scaling",
        ["[1,0.1,1]", "[1,0.2,1]"],
    )


def test_factorial_design_is_the_product_with_typed_values(tmp_path):
    sweep = Sweep(PEND, ("vgbp-lstd",), grid={"q": ["0.1", "1"], "model_k": ["10", "20", "30"]})
    points = plan(sweep, tmp_path / "s")
    assert [(p.values["q"], p.values["model_k"]) for p in points] == [
        (q, k) for q in (0.1, 1.0) for k in (10, 20, 30)
    ]
    assert all(isinstance(p.values["model_k"], int) for p in points)
    p = points[4]
    assert p.run.config.params["q"] == 1.0 and p.run.config.params["model_k"] == 20
    assert p.folder == tmp_path / "s" / "vgbp-lstd" / "q=1_model_k=20"
    assert not (tmp_path / "s").exists()  # planning creates nothing


def test_long_folder_names_are_cut_with_a_digest(tmp_path):
    from lrsel.sweep import point_folder

    a = point_folder(tmp_path, "vgbp-lstd", "nominal", {"rbf_low": [-1.25] * 60})
    b = point_folder(tmp_path, "vgbp-lstd", "nominal", {"rbf_low": [-1.25] * 59 + [-1.5]})
    assert len(a.name) == 200 and len(b.name) == 200 and a != b


def test_one_at_a_time_varies_each_axis_alone_around_the_defaults(tmp_path):
    spec = load_spec(PEND)
    base = agent_class("vgbp-lstd").resolve_params(spec)
    assert (base["q"], base["lam"]) == (0.5, 0.3)  # the task file's tuned values
    sweep = Sweep(
        PEND, ("vgbp-lstd",), grid={"q": ["0.1", "0.5", "1"], "lam": ["0", "0.3"]},
        design="one-at-a-time",
    )  # fmt: skip
    points = plan(sweep, tmp_path)
    got = [(p.values["q"], p.values["lam"]) for p in points]
    assert got == [(0.5, 0.3), (0.1, 0.3), (1.0, 0.3), (0.5, 0.0)]  # the base point once
    for p in points:
        changed = {k for k, v in p.run.config.params.items() if v != base[k]}
        assert len(changed) <= 1


def test_zip_varies_keys_together_and_variants_multiply(tmp_path):
    sweep = Sweep(
        PEND, ("vgbp-lstd",), zipped={"q": ["0.1", "1"], "lam": ["0", "0.6"]},
        variants=("nominal", "friction"),
    )  # fmt: skip
    points = plan(sweep, tmp_path)
    assert [(p.variant, p.values["q"], p.values["lam"]) for p in points] == [
        ("nominal", 0.1, 0.0), ("friction", 0.1, 0.0), ("nominal", 1.0, 0.6),
        ("friction", 1.0, 0.6),
    ]  # fmt: skip
    assert points[1].folder.parent.name == "vgbp-lstd@friction"


def test_random_points_are_in_range_log_uniform_and_the_same_for_the_same_seed(tmp_path):
    ranges = (RandomRange("q", 1e-3, 10.0, log=True), RandomRange("model_k", 5, 40))
    sweep = Sweep(PEND, ("vgbp-lstd",), random=ranges, samples=400, seed=7)
    params = agent_class("vgbp-lstd").params
    rows = np.array(_draw(sweep, params))
    q, k = rows[:, 0], rows[:, 1]
    assert len(q) == 400 and q.min() >= 1e-3 and q.max() <= 10
    assert np.all(k == np.round(k)) and k.min() >= 5 and k.max() <= 40
    # log-uniform: about a quarter of the points in each of the 4 decades
    counts = np.histogram(np.log10(q), bins=4, range=(-3, 1))[0]
    assert np.all(np.abs(counts - 100) < 40), counts
    assert np.all(np.abs(np.histogram(k, bins=5, range=(5, 40))[0] - 80) < 35)
    assert [list(r) for r in _draw(sweep, params)] == rows.tolist()
    assert [list(r) for r in _draw(Sweep(**{**sweep.__dict__, "seed": 8}), params)] != rows.tolist()
    few = Sweep(PEND, ("vgbp-lstd",), random=ranges, samples=5, seed=7)
    points = plan(few, tmp_path)
    assert [(p.values["q"], p.values["model_k"]) for p in points] == [
        tuple(r) for r in rows[:5].tolist()
    ]  # the first draws do not depend on how many are drawn
    assert all(type(p.values["model_k"]) is int for p in points)


# -- bad input: one line, exit 2, nothing started -----------------------------------------
BAD = [
    (["--grid", "q"], "--grid expects key=v1,v2"),
    (["--grid", "q="], "an empty value"),
    (["--grid", "q=0.1,,1"], "an empty value"),
    (["--grid", "model_scaling=[1,0.1,1"], "unbalanced brackets"),
    (["--grid", "nosuch=1,2"], "agent vgbp-lstd has no parameter 'nosuch'; valid keys:"),
    (["--grid", "q=0.1,-1"], "parameter q=-1: expected a finite number > 0"),
    (["--grid", "lam=0,1.5"], "parameter lam=1.5: expected a finite number >= 0 and <= 1"),
    (["--grid", "model_k=10,2.5"], "parameter model_k=2.5: expected an integer >= 1"),
    (["--grid", "model_scaling=[1,0.1]"], "parameter model_scaling=[1,0.1]: expected 3 values"),
    (["--random", "q=1:0.1", "--samples", "3"], "needs finite lo < hi"),
    (["--random", "q=a:b", "--samples", "3"], "--random expects key=lo:hi"),
    (["--random", "q=0.1:1:cubic", "--samples", "3"], "--random expects key=lo:hi"),
    (["--random", "q=0:1:log", "--samples", "3"], "a log range needs lo > 0"),
    (["--random", "q=0.1:1"], "--random needs --samples N"),
    (["--random", "lam=0:2", "--samples", "3"], "parameter lam=2"),
    (["--random", "action_form=0:1", "--samples", "3"], "is a choice, not a number"),
    (["--zip", "q=0.1,1", "--zip", "lam=0"], "--zip lists must have the same length"),
    (["--grid", "q=1", "--set", "q=2"], "parameter q is both swept and fixed with --set"),
    (["--grid", "q=1", "--grid", "q=2"], "parameter q is given twice with --grid"),
    (["--grid", "q=1", "--address", "x:1"], "--address needs --backend ray"),
    (["--grid", "q=1", "--backend", "slurm"], "unknown backend 'slurm'; accepted: local, ray"),
    (["--grid", "q=1", "--reps", "0"], "--reps must be at least 1"),
    (["--grid", "q=1", "--eval-every", "5"], "--eval-every needs --eval-trials of at least 1"),
    (["--grid", "q=1", "--variant", "nosuch"], "unknown variant of pendulum-swingup 'nosuch'"),
    (["--grid", "q=1", "--variant", "friction=-1"], "friction"),
]


@pytest.mark.parametrize(("extra", "message"), BAD, ids=[" ".join(b[0]) for b in BAD])
def test_bad_input_is_one_line_exit_2_and_nothing_started(tmp_path, capsys, extra, message):
    out = tmp_path / "s"
    args = ["sweep", PEND, "--agent", "vgbp-lstd", "--trials", "2", "--quiet", "--out", str(out)]
    code = main([*args, *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and message in err[0], err
    assert "Traceback" not in err[0]
    assert not out.exists()


def test_greedy_evaluation_of_an_agent_without_a_greedy_action_is_refused(tmp_path, capsys):
    out = tmp_path / "s"
    code = main(["sweep", PEND, "--agent", "random", "--eval-trials", "2", "--quiet",
                 "--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and err == [
        "lrsel sweep: error: agent random has no greedy action to evaluate; drop --eval-*"
    ]
    assert not out.exists()


def test_a_key_one_of_the_agents_lacks_is_refused(tmp_path, capsys):
    out = tmp_path / "s"
    code = main(["sweep", PEND, "--agent", "vgbp-lstd,vgbp-td", "--grid", "q=0.1,1",
                 "--quiet", "--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "agent vgbp-td has no parameter 'q'" in err[0]
    assert not out.exists()


# -- sweep.csv ----------------------------------------------------------------------------
def test_sweep_csv_has_one_row_per_point_and_agent_with_the_runs_figures(tmp_path):
    out = tmp_path / "s"
    sweep = Sweep(
        PEND, ("vgbp-lstd", "vgbp-td"), grid={"lam": ["0", "0.6"], "sigma": ["0.5"]},
        reps=2, trials=1, seed=1,
    )  # fmt: skip
    backend = InlineBackend()
    result = run_sweep(sweep, out, backend=backend, progress=False)
    assert backend.submitted == 2 * 2 * 2 and not result.failures
    with open(out / "sweep.csv", newline="") as f:
        reader = csv.DictReader(f)
        header, rows = reader.fieldnames, list(reader)
    assert header == ["agent", "variant", "lam", "sigma", *SWEEP_COLUMNS[2:]]
    assert [(r["agent"], r["lam"], r["sigma"]) for r in rows] == [
        (a, lam, s) for a in ("vgbp-lstd", "vgbp-td") for lam in ("0", "0.6") for s in ("0.5",)
    ]
    record = json.loads((out / "sweep.json").read_text())
    assert [p["folder"] for p in record["points"]] == [r["folder"] for r in rows]
    for row in rows:
        folder = out / row["folder"]
        config = json.loads((folder / "run.json").read_text())["configuration"]
        assert config["agent"]["name"] == row["agent"]
        assert config["agent"]["params"]["lam"] == float(row["lam"])
        assert config["agent"]["params"]["sigma"] == float(row["sigma"])
        # final return: the mean over repetitions of the last 10 % of trials (here: the only one)
        returns = [
            [float(r["return"]) for r in csv.DictReader(open(folder / f"rep-00{i}.csv"))]
            for i in range(2)
        ]
        assert math.isclose(float(row["final_return"]), np.mean([r[-1] for r in returns]))
        lo, hi = float(row["final_return_ci95_low"]), float(row["final_return_ci95_high"])
        assert lo < float(row["final_return"]) < hi
        assert row["reps"] == "2" and row["failed_reps"] == "0" and row["trials"] == "1"
        # the normalised score against the shipped optimal-control reference
        ref = json.loads(
            (Path(__file__).parents[1] / "lrsel/reference/data/pendulum-swingup__nominal.json")
            .read_text()
        )["summary"]["per_start"]  # fmt: skip
        start = 0 % len(ref["optimum_return"])
        opt, zero = ref["optimum_return"][start], ref["zero_return"][start]
        expected = np.mean([(r[-1] - zero) / (opt - zero) for r in returns])
        assert math.isclose(float(row["final_normalised_score"]), expected, rel_tol=1e-9)
        nlo, nhi = float(row["final_normalised_ci95_low"]), float(row["final_normalised_ci95_high"])
        assert nlo < expected < nhi
        assert row["greedy_return"] == "" and row["greedy_normalised_score"] == ""


def test_running_the_same_sweep_again_runs_nothing_and_a_larger_grid_reuses_points(tmp_path):
    out = tmp_path / "s"
    small = Sweep(PEND, ("random",), reps=2, trials=2)
    # the random agent has no parameters: a sweep over variants and seeds only
    run_sweep(small, out, backend=InlineBackend(), progress=False)
    files = {p: (p.stat().st_ino, p.stat().st_mtime_ns) for p in out.glob("*/*/rep-*")}
    assert len(files) == 4  # one point, 2 x (csv, json)
    again = InlineBackend()
    result = run_sweep(small, out, backend=again, progress=False)
    assert again.submitted == 0 and result.skipped == 2
    more = Sweep(PEND, ("random",), reps=3, trials=2, variants=("nominal", "friction"))
    bigger = InlineBackend()
    run_sweep(more, out, backend=bigger, progress=False)
    assert bigger.submitted == 3 + 1  # the new variant's 3 and the third nominal repetition
    assert {p: (p.stat().st_ino, p.stat().st_mtime_ns) for p in files} == files


def test_plot_takes_a_sweep_folder_as_its_points(tmp_path, capsys):
    out = tmp_path / "s"
    sweep = Sweep(PEND, ("random",), trials=2, variants=("nominal", "friction"))
    run_sweep(sweep, out, backend=InlineBackend(), progress=False)
    fig = tmp_path / "fig.png"
    assert main(["plot", str(out), "--out", str(fig)]) == 0
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from lrsel.results import compare_rows, find_runs

    assert find_runs(out) == [out / "random" / "default", out / "random@friction" / "default"]
    assert [row["label"] for row in compare_rows(out)] == ["random", "random (friction)"]


def test_a_folder_of_another_sweep_is_refused(tmp_path, capsys):
    out = tmp_path / "s"
    run_sweep(Sweep(PEND, ("random",), trials=2), out, backend=InlineBackend(), progress=False)
    code = main(["sweep", PEND, "--agent", "random", "--trials", "3", "--quiet", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "holds another sweep (differs in: trials)" in err[0]


# -- interrupted and continued ------------------------------------------------------------
def _children(pid: int) -> list[int]:
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            if int(stat.read_text().rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(stat.parent.name))
        except (OSError, IndexError, ValueError):
            continue
    return found


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


@pytest.mark.slow
def test_a_sweep_killed_part_way_continues_to_the_same_curves_without_rewriting(tmp_path):
    args = ["sweep", PEND, "--agent", "vgbp-lstd", "--grid", "lam=0,0.6", "--reps", "2",
            "--trials", "12", "--seed", "3", "--workers", "1", "--quiet", "--out", "s"]  # fmt: skip
    env = {**os.environ, "MUJOCO_GL": "disable"}
    command = [sys.executable, "-m", "lrsel.cli", *args]
    proc = subprocess.Popen(command, cwd=tmp_path, env=env, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
    out = tmp_path / "s"
    deadline = time.monotonic() + 300
    while not list(out.glob("*/*/rep-*.json")):
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.02)
    workers = _children(proc.pid)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=10)
    end = time.monotonic() + 10
    while any(_alive(p) for p in workers):
        assert time.monotonic() < end, "workers outlived the killed sweep"
        time.sleep(0.05)
    finished = sorted(out.glob("*/*/rep-*.json"))
    assert 1 <= len(finished) < 4, finished  # part-way
    kept = [f for j in finished for f in (j, j.with_suffix(".csv"))]
    before = {f: (f.stat().st_ino, f.stat().st_mtime_ns) for f in kept}

    again = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    assert f"continuing: {len(finished)} of 4 repetitions are finished" in again.stderr
    assert {f: (f.stat().st_ino, f.stat().st_mtime_ns) for f in kept} == before

    whole = tmp_path / "whole"
    sweep = Sweep(PEND, ("vgbp-lstd",), grid={"lam": ["0", "0.6"]}, reps=2, trials=12, seed=3)
    run_sweep(sweep, whole, backend=InlineBackend(), progress=False)
    assert len(rep_curves(out)) == 4 and rep_curves(out) == rep_curves(whole)
    assert (out / "sweep.csv").read_text() == (whole / "sweep.csv").read_text()


# -- Ray ----------------------------------------------------------------------------------
@pytest.mark.slow
def test_the_ray_backend_gives_the_local_curves(tmp_path):
    ray = pytest.importorskip("ray")
    from lrsel.ray_backend import RayBackend

    sweep = Sweep(PEND, ("vgbp-lstd", "random"), variants=("nominal", "friction"), trials=3,
                  seed=5)  # fmt: skip
    try:
        result = run_sweep(sweep, tmp_path / "ray", backend=lambda: RayBackend(2),
                           progress=False)  # fmt: skip
        assert not ray.is_initialized()  # the instance the backend started is shut down
    finally:
        ray.shutdown()
    assert result.finished == 4 and not result.failures
    run_sweep(sweep, tmp_path / "local", workers=2, progress=False)
    assert len(rep_curves(tmp_path / "ray")) == 4
    assert rep_curves(tmp_path / "ray") == rep_curves(tmp_path / "local")


def test_a_missing_ray_is_one_line(tmp_path, capsys, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_ray(name, *args, **kwargs):
        if name == "ray" or name.startswith("ray."):
            raise ImportError("No module named 'ray'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    out = tmp_path / "s"
    code = main(["sweep", PEND, "--agent", "random", "--backend", "ray", "--quiet",
                 "--out", str(out)])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and err == [
        "lrsel sweep: error: --backend ray needs Ray, which is not installed: "
        "pip install 'lrsel[ray]'"
    ]
    assert not out.exists()


# -- sensitivity ----------------------------------------------------------------------------
def _synthetic_sweep(out: Path, sweep: Sweep, scores: dict[tuple, float]) -> None:
    """A sweep folder as ``lrsel sweep`` writes it, with the given normalised scores (CI
    ±0.05) instead of learning."""
    from lrsel.records import write_csv, write_json
    from lrsel.sweep import _axes_record, sweep_columns, sweep_record, value_text

    points = plan(sweep, out)
    out.mkdir()
    write_json(
        out / "sweep.json", sweep_record(sweep, points, out, _axes_record(sweep, load_spec(PEND)))
    )
    rows = []
    for p in points:
        key = tuple(tuple(v) if isinstance(v, list) else v for v in p.values.values())
        s = scores[key]
        row = dict.fromkeys(sweep_columns(sweep.keys), "")
        row |= {"agent": p.agent, "variant": p.variant, "reps": 3, "failed_reps": 0,
                "trials": 10, "final_return": -1000 * (1 - s), "final_normalised_score": s,
                "final_normalised_ci95_low": s - 0.05, "final_normalised_ci95_high": s + 0.05,
                "folder": str(p.folder.relative_to(out))}  # fmt: skip
        row |= {k: value_text(p.values[k]) for k in sweep.keys}
        rows.append([row[c] for c in sweep_columns(sweep.keys)])
    write_csv(out / "sweep.csv", sweep_columns(sweep.keys), rows)


def test_tuning_effort_of_a_factorial_sweep(tmp_path):
    from lrsel.sensitivity import load_studies, sensitivity_report, tuning_effort

    qs, lams = (0.01, 0.1, 1.0, 10.0), (0.0, 0.5)
    table = {0.0: (0.2, 0.8, 0.9, 0.5), 0.5: (0.1, 0.7, 0.85, 0.3)}
    scores = {(q, lam): table[lam][i] for i, q in enumerate(qs) for lam in lams}
    sweep = Sweep(PEND, ("vgbp-lstd",), grid={"q": [str(q) for q in qs], "lam": ["0", "0.5"]})
    out = tmp_path / "s"
    _synthetic_sweep(out, sweep, scores)
    (study,) = load_studies(out)
    e = tuning_effort(study)
    assert e["best"] == {"values": {"q": "1", "lam": "0"}, "score": 0.9}
    assert e["share_within_90pct"] == 2 / 8  # 0.9 and 0.85 are >= 0.81
    q, lam = e["one_at_a_time"]["q"], e["one_at_a_time"]["lam"]
    assert math.isclose(q["loss_step"], 0.9 - 0.5) and math.isclose(q["loss_range"], 0.9 - 0.2)
    assert math.isclose(lam["loss_step"], 0.05) and math.isclose(lam["loss_range"], 0.05)
    assert (q["worst_value"], q["best_value"], lam["worst_value"]) == ("0.01", "1", "0.5")
    line = next(ln for ln in study.lines if ln.key == "q")
    assert line.log and line.x == list(qs) and line.score == list(table[0.0])
    assert line.low == [s - 0.05 for s in table[0.0]]
    assert not next(ln for ln in study.lines if ln.key == "lam").log  # 0 and 0.5: linear
    md = sensitivity_report([out], tmp_path / "r")
    assert md.read_text().count("| vgbp-lstd | factorial | 8 × 3 × 10 | 0.9 (q=1, lam=0) | 25 % |")
    assert (tmp_path / "r" / "sensitivity.png").stat().st_size > 10_000
    saved = json.loads((tmp_path / "r" / "sensitivity.json").read_text())["studies"][0]
    assert saved["share_within_90pct"] == 0.25


def test_one_at_a_time_losses_are_around_the_base_point_and_vectors_use_their_varying_entry(
    tmp_path,
):
    from lrsel.sensitivity import load_studies, tuning_effort

    sweep = Sweep(
        PEND, ("vgbp-lstd",), design="one-at-a-time",
        grid={"model_k": ["10", "30", "50"], "model_scaling": ["[1,0.05,1]", "[1,0.5,1]"]},
    )  # fmt: skip
    base_w = [1.0, 0.1, 1.0]  # the task file's W
    scores = {
        (30, tuple(base_w)): 0.6,  # the base point, not the best
        (10, tuple(base_w)): 0.3,
        (50, tuple(base_w)): 0.7,
        (30, (1.0, 0.05, 1.0)): 0.5,
        (30, (1.0, 0.5, 1.0)): 0.1,
    }
    out = tmp_path / "s"
    _synthetic_sweep(out, sweep, scores)
    (study,) = load_studies(out)
    e = tuning_effort(study)
    assert e["anchor"]["values"] == {"model_k": "30", "model_scaling": "1,0.1,1"}
    assert e["best"]["score"] == 0.7 and e["share_within_90pct"] == 1 / 5  # >= 0.63: only 0.7
    k, w = e["one_at_a_time"]["model_k"], e["one_at_a_time"]["model_scaling"]
    assert math.isclose(k["loss_step"], 0.6 - 0.3) and math.isclose(k["loss_range"], 0.3)
    assert math.isclose(w["loss_step"], 0.6 - 0.1) and math.isclose(w["loss_range"], 0.5)
    line = next(ln for ln in study.lines if ln.key == "model_scaling")
    assert line.label == "model_scaling[1]" and line.x == [0.05, 0.1, 0.5]


def test_sensitivity_of_a_folder_that_is_no_sweep_is_one_line(tmp_path, capsys):
    code = main(["sensitivity", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "is not a sweep folder" in err[0]


# -- greedy evaluation in a sweep -----------------------------------------------------------
LEARNING = ("trial", "return", "discounted_return", "steps", "terminated", "success")


@pytest.mark.slow
def test_a_sweep_with_greedy_evaluation_fills_the_greedy_columns_and_keeps_the_curves(tmp_path):
    grid = {"lam": ["0", "0.6"]}
    plain = Sweep(PEND, ("vgbp-lstd",), grid=grid, reps=2, trials=3, seed=4)
    greedy = Sweep(PEND, ("vgbp-lstd",), grid=grid, reps=2, trials=3, seed=4, eval_every=2,
                   eval_trials=2)  # fmt: skip
    run_sweep(plain, tmp_path / "plain", backend=InlineBackend(), progress=False)
    result = run_sweep(greedy, tmp_path / "greedy", backend=InlineBackend(), progress=False)
    for row in result.rows:
        folder = tmp_path / "greedy" / row["folder"]
        per_rep = []
        for rep in range(2):
            with open(folder / f"eval-{rep:03d}.csv") as f:
                evals = list(csv.DictReader(f))
            assert sorted({int(e["trial"]) for e in evals}) == [2, 3]  # after 2 and after 3
            last = [float(e["return"]) for e in evals if e["trial"] == "3"]
            assert len(last) == 2
            per_rep.append(np.mean(last))
        assert math.isclose(float(row["greedy_return"]), np.mean(per_rep))
        assert row["greedy_normalised_score"] != ""
        # evaluating greedily leaves the learning curves as they are
        for rep in range(2):
            with (
                open(folder / f"rep-{rep:03d}.csv") as f,
                open(tmp_path / "plain" / row["folder"] / f"rep-{rep:03d}.csv") as g,
            ):
                assert [[r[c] for c in LEARNING] for r in csv.DictReader(f)] == [
                    [r[c] for c in LEARNING] for r in csv.DictReader(g)
                ]
