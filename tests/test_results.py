"""Results other tools read: strict JSON, identity columns, one trial numbering, per-trial
metrics, greedy evaluation kept apart from learning."""

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lrsel.agents import agent_class
from lrsel.agents.baselines import ZeroAgent
from lrsel.domains.pendulum_swings import count_swings
from lrsel.experiment import (
    CSV_COLUMNS,
    DIVERGENCE_AFTER,
    DIVERGENCE_TRIALS,
    EVAL_CSV_COLUMNS,
    IDENTITY_COLUMNS,
    ROW_COLUMNS,
    Divergence,
    RunConfig,
    RunObserver,
    evaluation_seed,
    repetition,
    run_repetition,
)
from lrsel.loading import load
from lrsel.records import json_text, write_json
from lrsel.spec import load_spec

PEND, ARM = "pendulum-swingup", "arm-regulator"


def lrsel(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "lrsel.cli", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        env={**os.environ, "MUJOCO_GL": "disable"},
        timeout=600,
    )


def strict_load(text: str):
    def refuse(name):
        raise ValueError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


def read_csv(path: Path) -> list[dict]:
    with open(path) as f:
        return list(csv.DictReader(f))


def learning_columns(path: Path) -> list[list[str]]:
    """Every column of a learning CSV but the wall time."""
    with open(path) as f:
        rows = list(csv.reader(f))
    wall = rows[0].index("wall_s")
    return [r[:wall] + r[wall + 1 :] for r in rows]


# -- strict JSON --------------------------------------------------------------------------
def test_json_text_writes_null_for_nan_and_infinity(tmp_path):
    data = {"a": math.nan, "b": [1.0, math.inf, -math.inf], "c": np.float64("nan"),
            "d": np.array([1.5, np.nan]), "e": np.int64(3),
            "f": (np.bool_(True), None)}  # fmt: skip
    assert strict_load(json_text(data)) == {
        "a": None, "b": [1.0, None, None], "c": None, "d": [1.5, None], "e": 3, "f": [True, None]
    }  # fmt: skip
    write_json(tmp_path / "x.json", data)
    assert strict_load((tmp_path / "x.json").read_text())["b"] == [1.0, None, None]
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]  # no temporary file left


def test_every_json_file_of_a_one_repetition_run_is_strict(tmp_path):
    # One repetition: no confidence interval (it used to be written as NaN).
    out = lrsel("run", PEND, "--agent", "zero", "--trials", "2", "--out", "r", "--quiet",
                cwd=tmp_path)  # fmt: skip
    assert out.returncode == 0, out.stderr
    files = sorted((tmp_path / "r").glob("*.json"))
    assert {p.name for p in files} == {"run.json", "rep-000.json", "summary.json"}
    for path in files:
        strict_load(path.read_text())
    summary = strict_load((tmp_path / "r" / "summary.json").read_text())
    assert summary["final_return_ci95"] == [None, None]
    assert summary["greedy_return_ci95"] == [None, None]
    # the normalised score is a number (shipped reference) and its reason null
    assert isinstance(summary["final_normalised_score"], float)
    assert summary["normalised_score_reason"] is None
    assert "95% CI n/a with one repetition" in out.stderr


def test_without_a_reference_the_score_is_null_with_a_reason(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))  # an empty user cache
    variant = "friction=0.5x"  # no shipped reference for a variant
    out = lrsel("run", PEND, "--agent", "zero", "--trials", "1", "--variant", variant,
                "--out", "r", "--quiet", cwd=tmp_path)  # fmt: skip
    assert out.returncode == 0, out.stderr
    summary = strict_load((tmp_path / "r" / "summary.json").read_text())
    assert summary["final_normalised_score"] is None
    assert summary["greedy_normalised_score"] is None
    assert f"lrsel reference {PEND} --variant {variant}" in summary["normalised_score_reason"]
    assert summary["greedy_score_reason"] == summary["normalised_score_reason"]
    assert "normalised score n/a: no reference" in out.stderr


# -- identity columns and trial numbering -------------------------------------------------
def test_every_csv_has_identity_columns_and_trials_from_one(tmp_path):
    out = lrsel("run", ARM, "--agent", "zero", "--trials", "3", "--reps", "2", "--seed", "5",
                "--eval-trials", "2", "--out", "r", "--quiet", cwd=tmp_path)  # fmt: skip
    assert out.returncode == 0, out.stderr
    run = tmp_path / "r"
    for rep in (0, 1):
        rows = read_csv(run / f"rep-{rep:03d}.csv")
        assert list(rows[0]) == list(CSV_COLUMNS)
        assert [r["trial"] for r in rows] == ["1", "2", "3"]
        for r in rows:
            assert (r["task"], r["variant"], r["agent"], r["rep"], r["seed"]) == (
                ARM,
                "nominal",
                "zero",
                str(rep),
                "5",
            )
        ev = read_csv(run / f"eval-{rep:03d}.csv")
        assert list(ev[0]) == list(EVAL_CSV_COLUMNS)
        assert [(r["trial"], r["eval_trial"]) for r in ev] == [("3", "1"), ("3", "2")]
        assert {r["rep"] for r in ev} == {str(rep)}
    agg = read_csv(run / "aggregate.csv")
    assert list(agg[0])[-len(IDENTITY_COLUMNS) :] == list(IDENTITY_COLUMNS)
    assert [r["trial"] for r in agg] == ["1", "2", "3"] and {r["rep"] for r in agg} == {""}
    summary = json.loads((run / "summary.json").read_text())
    assert 1 <= summary["trials_to_90pct"] <= 3


# -- per-trial metrics --------------------------------------------------------------------
def test_count_swings_by_hand():
    theta = np.full(9, 3.0)
    # one pull (+), one reversal (−), then up: 2 swings; jitter inside ±0.5 rad/s is ignored
    omega = np.array([0.0, 0.3, 2.0, 0.4, -0.3, -3.0, -0.2, 0.1, -1.0])
    theta[-1] = 0.2  # near the top at the last step
    assert count_swings(theta, omega) == 2
    theta[-1] = 2.0  # never near the top: not defined
    assert count_swings(theta, omega) is None
    # straight up at the first push: 1 swing; θ wrapped (2π − 0.1 is near the top)
    assert count_swings(np.array([3.0, 2 * np.pi - 0.1]), np.array([1.0, 1.0])) == 1
    # three reversals before the top
    assert count_swings(np.r_[np.full(4, 3.0), 0.0], np.array([1.0, -1, 1, -1, 0])) == 4


def plain_swings(theta, omega):
    """Swings by a plain loop over the steps, in M5's words ("" where not defined)."""
    near = [k for k in range(len(theta)) if abs(theta[k]) < 0.3]
    if not near:
        return ""
    last, reversals = 0, 0
    for w in omega[: near[0]]:
        d = 1 if w > 0.5 else -1 if w < -0.5 else 0
        if d and last and d != last:
            reversals += 1
        last = d or last
    return 1 + reversals


class KeepStates(RunObserver):
    def start(self, config, rep, env, agent) -> None:
        self.records = []

    def end_trial(self, record, env, agent) -> None:
        self.records.append(record)


def test_reached_top_and_swings_from_the_trials_own_states():
    spec = load_spec(PEND)
    params = agent_class("vgbp-lstd").resolve_params(spec)
    cfg = RunConfig(PEND, "vgbp-lstd", params, trials=5, seed=0)
    keep = KeepStates()
    rows = run_repetition(cfg, 0, observer=keep)
    col = {c: i for i, c in enumerate(ROW_COLUMNS)}
    seen_top = False
    for row, rec in zip(rows, keep.records, strict=True):
        theta = np.r_[rec.start_state[0], rec.states[:, 0]]
        omega = np.r_[rec.start_state[1], rec.states[:, 1]]
        top = bool(np.any(np.abs(rec.states[:, 0]) < 0.1))
        assert row[col["reached_top"]] == int(top)
        seen_top |= top
        assert row[col["swings"]] == plain_swings(theta, omega)
    assert seen_top  # the check above saw both kinds (seed 0 reaches the top by trial 5)
    assert row[col["actor_updates"]] == 0 and row[col["diverged"]] == 0  # VGBP: no actor


def test_arm_reached_top_means_the_goal_region_and_has_no_swings():
    rows = run_repetition(RunConfig(ARM, "zero", {}, trials=2), 0)
    col = {c: i for i, c in enumerate(ROW_COLUMNS)}
    for row in rows:  # the zero action stays in its corner, 1 rad from the centre
        assert row[col["reached_top"]] == 0 and row[col["swings"]] == ""


class CountingActor(ZeroAgent):
    """Zero action; one 'actor update' per step, and actor parameters that grow past 10³
    during trial 3."""

    def __init__(self, *args) -> None:
        super().__init__(*args)
        self.theta = np.zeros(3)

    def observe(self, s, a, r, s_next, terminal) -> None:
        self.actor_updates += 1
        self.theta += 4.0

    def actor_parameters(self):
        return self.theta


def test_actor_updates_per_trial_and_divergence_by_the_actor_parameters():
    spec = load_spec(PEND)
    agent = CountingActor(spec, {}, np.random.default_rng(0))
    rows = run_repetition(RunConfig(PEND, "zero", {}, trials=4), 0, agent=agent)
    col = {c: i for i, c in enumerate(ROW_COLUMNS)}
    assert [r[col["actor_updates"]] for r in rows] == [r[col["steps"]] for r in rows]
    # ϑ = 400 k after trial k of 100 steps: above 10³ from trial 3 on, and it stays flagged
    assert [r[col["diverged"]] for r in rows] == [0, 0, 1, 1]


def test_divergence_by_returns_below_the_zero_action_after_trial_50():
    zero = -100 * 5 * np.pi**2  # the pendulum hanging still for 100 steps (5 θ² per step)
    d = Divergence(RunConfig(PEND, "zero", {}, trials=100), ZeroAgent(load_spec(PEND), {}, None))
    flags = []
    for trial in range(DIVERGENCE_AFTER + 30):
        # worse than zero on every trial, with one good trial at trial 55 (index 54)
        ret = zero + 100.0 if trial == 54 else zero - 1.0
        flags.append(d.update(trial, ret))
    first = flags.index(True) + 1  # 1-based trial number
    # trials 56..65 are the first 10 consecutive ones after trial 50 (trial 55 broke a run)
    assert first == 55 + DIVERGENCE_TRIALS
    assert all(flags[first - 1 :])


# -- greedy evaluation --------------------------------------------------------------------
@pytest.mark.slow
def test_greedy_evaluation_does_not_change_the_learning_curve(tmp_path):
    common = ("run", PEND, "--agent", "vgbp-lstd", "--trials", "4", "--reps", "2", "--seed", "9",
              "--quiet")  # fmt: skip
    for name, extra in (("none", ("--eval-trials", "0")), ("every", ("--eval-every", "1",
                        "--eval-trials", "2")), ("end", ("--save-agents",))):  # fmt: skip
        out = lrsel(*common, *extra, "--out", name, cwd=tmp_path)
        assert out.returncode == 0, out.stderr
    for rep in ("rep-000.csv", "rep-001.csv"):
        base = learning_columns(tmp_path / "none" / rep)
        assert learning_columns(tmp_path / "every" / rep) == base
        assert learning_columns(tmp_path / "end" / rep) == base
    assert not (tmp_path / "none" / "eval-000.csv").exists()
    every = read_csv(tmp_path / "every" / "eval-000.csv")
    assert [(r["trial"], r["eval_trial"]) for r in every] == [
        (str(t), str(j)) for t in (1, 2, 3, 4) for j in (1, 2)
    ]
    # each evaluation starts from the same seed: the final one does not depend on earlier ones
    end = read_csv(tmp_path / "end" / "eval-000.csv")
    assert [r["return"] for r in end[:2]] == [r["return"] for r in every if r["trial"] == "4"]

    # an independent greedy rollout of the saved final agent reproduces the evaluation
    spec = load_spec(PEND)
    agent = agent_class("vgbp-lstd").load(tmp_path / "end" / "rep-000.agent")
    cfg = RunConfig(PEND, "vgbp-lstd", {}, trials=4, seed=9, eval_trials=4)
    env = load(PEND, seed=evaluation_seed(cfg, 0))
    for row in end:
        ts, ret, disc, g = env.reset(), 0.0, 0.0, 1.0
        states = [env.task.last_state.copy()]
        while not ts.last():
            ts = env.step(agent.greedy_action(ts.observation["state"]))
            ret, disc, g = ret + ts.reward, disc + g * ts.reward, g * spec.discount
            states.append(env.task.last_state.copy())
        assert float(row["return"]) == ret and float(row["discounted_return"]) == disc
        theta, omega = np.array(states).T
        assert row["reached_top"] == str(int(np.any(np.abs(theta[1:]) < 0.1)))
        assert row["swings"] == str(plain_swings(theta, omega))

    summary = json.loads((tmp_path / "every" / "summary.json").read_text())
    finals = [
        np.mean([float(r["return"]) for r in read_csv(tmp_path / "every" / f) if r["trial"] == "4"])
        for f in ("eval-000.csv", "eval-001.csv")
    ]
    assert summary["greedy_return"] == pytest.approx(np.mean(finals), rel=1e-12)
    ref = summary["reference"]
    expected = (np.mean(finals) - ref["zero_return"]) / (ref["optimum_return"] - ref["zero_return"])
    assert summary["greedy_normalised_score"] == pytest.approx(expected, rel=1e-12)
    assert summary["greedy_curve"]["trial"] == [1, 2, 3, 4]


def test_evaluation_is_part_of_the_configuration(tmp_path):
    args = ("run", PEND, "--agent", "zero", "--trials", "2", "--out", "r", "--quiet")
    assert lrsel(*args, cwd=tmp_path).returncode == 0
    other = lrsel(*args, "--eval-trials", "1", cwd=tmp_path)
    assert other.returncode == 2 and "differs in: evaluation" in other.stderr


@pytest.mark.parametrize(
    "extra, message",
    [
        (("--eval-every", "0"), "--eval-every must be at least 1"),
        (("--eval-trials", "-1"), "--eval-trials must be at least 0"),
        (("--eval-every", "2", "--eval-trials", "0"), "--eval-every needs --eval-trials"),
    ],
)
def test_bad_evaluation_options_are_one_line(tmp_path, monkeypatch, capsys, extra, message):
    from lrsel.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["run", PEND, "--agent", "zero", *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and not list(tmp_path.iterdir())


def test_an_agent_without_a_greedy_action_is_not_evaluated(tmp_path):
    out = lrsel("run", PEND, "--agent", "random", "--trials", "1", "--out", "r", "--quiet",
                cwd=tmp_path)  # fmt: skip
    assert out.returncode == 0 and not (tmp_path / "r" / "eval-000.csv").exists()
    bad = lrsel("run", PEND, "--agent", "random", "--eval-trials", "2", cwd=tmp_path)
    assert bad.returncode == 2 and "has no greedy action" in bad.stderr


def test_repetition_returns_learning_rows_and_evaluations():
    cfg = RunConfig(PEND, "zero", {}, trials=3, eval_every=2, eval_trials=1)
    result = repetition(cfg, 0)
    assert [r[0] for r in result.rows] == [1, 2, 3]
    assert [r[:2] for r in result.evaluations] == [(2, 1), (3, 1)]
    # the zero policy: its greedy trials are its learning trials
    assert result.evaluations[0][2] == result.rows[0][1]


# -- the loader and lrsel compare -----------------------------------------------------------
def write_run(out: Path, config: RunConfig) -> None:
    """A run folder written in this process by the runner's own writers."""
    from lrsel.experiment import run_config_record
    from lrsel.runs import Run, claim_folder, write_repetition, write_summary

    run = Run(config, out)
    claim_folder(out, run.fingerprint, run.configuration)
    for rep in range(config.reps):
        res = repetition(config, rep)
        record = run_config_record(config, rep) | {"kind": "learn", "fingerprint": run.fingerprint}
        write_repetition(run, rep, res.rows, record, None, res.evaluations)
    write_summary(run)


def test_loader_round_trip(tmp_path):
    from lrsel.results import load_run, load_runs, to_numpy

    config = RunConfig(PEND, "zero", {}, trials=3, reps=2, seed=4, eval_trials=2)
    write_run(tmp_path / "r", config)
    rows = load_run(tmp_path / "r")
    expected = []
    for rep in (0, 1):
        for row in repetition(config, rep).rows:
            d = dict(zip(ROW_COLUMNS, row, strict=True))
            d["swings"] = None if d["swings"] == "" else d["swings"]
            expected.append(d | {"task": PEND, "variant": "nominal", "agent": "zero",
                                 "rep": rep, "seed": 4, "run": str(tmp_path / "r")})  # fmt: skip
    skip_wall = [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]
    assert skip_wall == [{k: v for k, v in r.items() if k != "wall_s"} for r in expected]
    assert all(type(r["trial"]) is int and type(r["return"]) is float for r in rows)
    ev = load_run(tmp_path / "r", "eval")
    assert [(r["rep"], r["trial"], r["eval_trial"]) for r in ev] == [
        (0, 3, 1), (0, 3, 2), (1, 3, 1), (1, 3, 2)
    ]  # fmt: skip
    agg = load_run(tmp_path / "r", "aggregate")
    assert [r["trial"] for r in agg] == [1, 2, 3] and {r["rep"] for r in agg} == {None}
    array = to_numpy(rows)
    assert array["return"].tolist() == [r["return"] for r in rows]
    assert array.dtype["trial"] == np.int64 and array.dtype["swings"] == np.float64
    assert np.isnan(array["swings"]).all()  # the zero action never swings up
    assert array["agent"].tolist() == ["zero"] * 6
    # a folder of runs (a sweep) reads as all of them
    write_run(tmp_path / "sweep" / "p1", config)
    write_run(tmp_path / "sweep" / "nested" / "p2", RunConfig(PEND, "zero", {}, trials=2))
    both = load_runs(tmp_path / "sweep")
    assert sorted({r["run"] for r in both}) == [
        str(tmp_path / "sweep" / "nested" / "p2"), str(tmp_path / "sweep" / "p1")
    ]  # fmt: skip
    assert len(both) == 6 + 2


def test_loader_to_pandas(tmp_path):
    import pandas as pd

    from lrsel.results import load_run

    write_run(tmp_path / "r", RunConfig(PEND, "zero", {}, trials=2))
    df = load_run(tmp_path / "r", format="pandas")
    rows = load_run(tmp_path / "r")
    assert isinstance(df, pd.DataFrame) and list(df["trial"]) == [1, 2]
    assert list(df.columns) == list(rows[0])  # the rows' columns, in their order
    for column in ("return", "trial"):
        assert df[column].tolist() == [r[column] for r in rows]


def t_interval(x: np.ndarray) -> tuple[float, float]:
    from scipy import stats

    half = stats.t.ppf(0.975, len(x) - 1) * np.std(x, ddof=1) / np.sqrt(len(x))
    return float(np.mean(x) - half), float(np.mean(x) + half)


@pytest.mark.slow
def test_compare_table_against_the_csv_files(tmp_path):
    spec = load_spec(PEND)
    for name, sigma in (("a", 1.0), ("b", 0.5)):
        params = agent_class("vgbp-lstd").resolve_params(spec, {"sigma": sigma})
        config = RunConfig(PEND, "vgbp-lstd", params, trials=10, reps=2, seed=1, eval_trials=2)
        write_run(tmp_path / "sweep" / name, config)
    out = lrsel("compare", "sweep", "--table", "t.csv", "--out", "fig.png", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    table = read_csv(tmp_path / "t.csv")
    from lrsel.results import COMPARE_COLUMNS

    assert list(table[0]) == list(COMPARE_COLUMNS) and len(table) == 2
    assert (tmp_path / "fig.png").read_bytes()[:4] == b"\x89PNG"
    md = (tmp_path / "t.md").read_text()
    assert md.count("\n| vgbp-lstd sigma=") == 2 and md == out.stdout
    ref = json.loads(Path("lrsel/reference/data/pendulum-swingup__nominal.json").read_text())
    opt, zero = ref["summary"]["optimum_return"], ref["summary"]["zero_return"]
    for row, name, sigma in zip(table, ("a", "b"), ("1", "0.5"), strict=True):
        assert row["differs"] == f"sigma={sigma}" and row["agent"] == "vgbp-lstd"
        reps = [read_csv(tmp_path / "sweep" / name / f"rep-00{r}.csv") for r in (0, 1)]
        R = np.array([[float(x["return"]) for x in rows] for rows in reps])  # (2, 10)
        tail = R[:, -1:]  # the last 10 % of 10 trials: one trial
        final = tail.mean()
        lo, hi = t_interval(tail.mean(axis=1))
        assert float(row["final_return"]) == pytest.approx(final, rel=1e-12)
        assert float(row["final_return_ci95_low"]) == pytest.approx(lo, rel=1e-9)
        assert float(row["final_return_ci95_high"]) == pytest.approx(hi, rel=1e-9)
        norm = (final - zero) / (opt - zero)
        assert float(row["final_normalised_score"]) == pytest.approx(norm, rel=1e-9)
        curve = R.mean(axis=0)
        target = curve[0] + 0.9 * (final - curve[0])
        reached = curve >= target if final >= curve[0] else curve <= target
        assert int(row["trials_to_90pct"]) == int(np.argmax(reached)) + 1
        assert float(row["interaction_s_to_90pct"]) == pytest.approx(
            (int(np.argmax(reached)) + 1) * 100 * 0.03
        )
        S = np.array([[float(x["success"]) for x in rows] for rows in reps])
        assert float(row["final_success_rate"]) == S[:, -1:].mean()
        ev = [read_csv(tmp_path / "sweep" / name / f"eval-00{r}.csv") for r in (0, 1)]
        G = np.array([[float(x["return"]) for x in rows] for rows in ev])  # (2 reps, 2 trials)
        assert float(row["greedy_return"]) == pytest.approx(G.mean(), rel=1e-12)
        glo, ghi = t_interval(G.mean(axis=1))
        assert float(row["greedy_return_ci95_low"]) == pytest.approx(glo, rel=1e-9)
        gnorm = (G.mean() - zero) / (opt - zero)
        assert float(row["greedy_normalised_score"]) == pytest.approx(gnorm, rel=1e-9)


def test_compare_refuses_what_is_not_a_run(tmp_path, monkeypatch, capsys):
    from lrsel.cli import main

    monkeypatch.chdir(tmp_path)
    (tmp_path / "empty").mkdir()
    for args, message in (
        (("compare", "nowhere"), "nowhere is not a run folder"),
        (("compare", "empty"), "empty holds no run folder"),
        (("compare", "empty", "--table", "x.txt"), "--table expects a .csv"),
    ):
        assert main(list(args)) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err
    assert [p.name for p in tmp_path.iterdir()] == ["empty"]  # no table written


def test_the_readmes_recording_reader_gives_back_the_run(tmp_path):
    from lrsel.inspect.recording import RerunRecorder
    from lrsel.inspect.sinks import Sink

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    blocks = readme.split("```python\n")
    (code,) = [b.split("```")[0] for b in blocks if "def rrd_table" in b]
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)  # the README's code, as printed
    path = tmp_path / "run.rrd"
    rows = run_repetition(RunConfig(PEND, "random", {}, trials=2, seed=3), 0,
                          observer=RerunRecorder(Sink("file", str(path))))  # fmt: skip
    steps = namespace["rrd_table"](path)
    curve = namespace["rrd_table"](path, ["/trial/return"])
    assert [r["/trial/return"] for r in curve] == [row[1] for row in rows]
    assert [r["trial"] for r in curve] == [row[0] for row in rows]  # numbered from 1 too
    assert len(steps) == sum(row[3] for row in rows)
    for row in rows:
        rewards = [r["/reward"] for r in steps if r["trial"] == row[0]]
        assert math.fsum(rewards) == pytest.approx(row[1], rel=1e-12)
    assert all(abs(r["/state/theta"]) <= np.pi for r in steps)


def test_every_json_writer_goes_through_the_strict_helper():
    """No module writes JSON text of its own: ``json.dump``/``json.dumps`` appear only in
    ``lrsel/records.py`` (the helper), in fingerprints (hashed) and comparisons, never written."""
    root = Path(__file__).resolve().parents[1]
    hashed = {
        "lrsel/runs.py",
        "lrsel/agents/base.py",
        "lrsel/reference/compute.py",
        "lrsel/results.py",
    }  # fmt: skip (results: compares parameter values)
    for path in sorted((root / "lrsel").rglob("*.py")) + sorted((root / "scripts").glob("*.py")):
        name = path.relative_to(root).as_posix()
        text = path.read_text()
        if name == "lrsel/records.py" or ("json.dump" not in text):
            continue
        assert name in hashed, f"{name} writes JSON without lrsel.records.write_json"


def test_a_reference_record_is_written_strictly(tmp_path):
    from lrsel.reference import store

    path = store.save({"summary": {"optimum_return": math.nan}, "x": math.inf}, PEND, "v",
                      tmp_path)  # fmt: skip
    assert strict_load(path.read_text()) == {"summary": {"optimum_return": None}, "x": None}
