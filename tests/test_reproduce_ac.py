"""The metric and verdict functions of scripts/reproduce_ac.py on synthetic inputs with
known answers: the median's order-statistic CI against the published table, M3 from the
``reached_top`` column, the finished-repetition count from the files, and the C4.1 and
C8.6-C8.11 verdicts (THESIS-AC §10's criteria) on hand-made CIs."""

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def ac():
    spec = importlib.util.spec_from_file_location("reproduce_ac", ROOT / "scripts/reproduce_ac.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["reproduce_ac"] = module
    spec.loader.exec_module(module)
    return module


def point(mean, half, m1=20.0, m1_half=2.0, t90=20, n=5, trials=40):
    """A sweep point's metrics as ``measure_folder`` gives them (only what verdicts read)."""
    return {"final": (mean, mean - half, mean + half), "m1_ci": (m1, m1 - m1_half, m1 + m1_half),
            "t90": t90, "n": n, "trials": trials}  # fmt: skip


def test_median_ci_is_the_order_statistic_interval_of_the_tables(ac):
    # n = 20: the distribution-free 95 % interval of the median is x(6) .. x(15) (coverage
    # 1 - 2 P(B(20, 1/2) <= 5) = 0.959); n = 10: x(2) .. x(9); n = 5: none at 95 %
    x = np.arange(1.0, 21.0)[::-1]
    assert ac.median_ci(x) == (10.5, 6.0, 15.0)
    assert ac.median_ci(np.arange(1.0, 11.0)) == (5.5, 2.0, 9.0)
    med, lo, hi = ac.median_ci(np.arange(1.0, 6.0))
    assert med == 3.0 and math.isnan(lo) and math.isnan(hi)
    # a repetition that never reached the top counts as later than every other one
    assert ac.median_ci(np.array([1.0, 2.0, np.nan]))[0] == 2.0


def test_c41_verdict_uses_the_fifty_percent_rule_and_the_median_ci(ac):
    assert ac.c41_verdict(np.full(20, 6.0)).startswith("reproduced (within ±50 %, and 6 inside")
    assert ac.c41_verdict(np.full(20, 8.0)) == (
        "reproduced within ±50 % (6 outside the CI of the median)"
    )
    assert ac.c41_verdict(np.full(20, 10.0)).startswith("differs")
    assert "too few" in ac.c41_verdict(np.array([5.0, 6.0]))


def write_rep(folder: Path, rep: int, fingerprint: str, rows: int, agent: bool = False):
    (folder / f"rep-{rep:03d}.json").write_text(json.dumps({"fingerprint": fingerprint}))
    lines = ["trial,return,success"] + [f"{t + 1},{-100.0 * t},0" for t in range(rows)]
    (folder / f"rep-{rep:03d}.csv").write_text("\n".join(lines) + "\n")
    if agent:
        (folder / f"rep-{rep:03d}.agent").write_bytes(b"")


def test_finished_reps_counts_only_complete_files_of_the_folders_fingerprint(ac, tmp_path):
    conf = {"kind": "learn-save-agent", "trials": 4}
    (tmp_path / "run.json").write_text(json.dumps({"fingerprint": "abc", "configuration": conf}))
    write_rep(tmp_path, 0, "abc", 4, agent=True)  # finished
    write_rep(tmp_path, 1, "old", 4, agent=True)  # another configuration's
    write_rep(tmp_path, 2, "abc", 3, agent=True)  # a trial short
    write_rep(tmp_path, 3, "abc", 4)  # no agent file, but the run keeps its agents
    write_rep(tmp_path, 5, "abc", 4, agent=True)  # finished
    (tmp_path / "rep-004.failed.json").write_text(json.dumps({"fingerprint": "abc"}))
    (tmp_path / "rep-006.failed.json").write_text(json.dumps({"fingerprint": "old"}))
    assert ac.finished_reps(tmp_path) == ([0, 5], 4, 1)
    assert ac.finished_reps(tmp_path / "absent") == ([], 0, 0)


def test_overlap_of_intervals(ac):
    assert ac.overlap([(0, -1, 1), (1.5, 0.5, 2.5), (0.8, 0.9, 3)]) is True
    assert ac.overlap([(0, -1, 1), (3, 2, 4)]) is False
    assert ac.overlap([(0, -1, 1)]) is None
    assert ac.overlap([(0, -1, 1), (0, math.nan, math.nan)]) is None


def test_interval_verdict_c86_c87(ac):
    inside_close = {"0.0001": point(-1000, 100), "0.001": point(-1050, 100),
                    "0.01": point(-980, 100), "0.1": point(-2000, 100)}  # fmt: skip
    text, verdict = ac.interval_verdict(inside_close, 1e-4, 1e-2)
    assert verdict.startswith("reproduced")
    assert "below every inside CI: ['0.1']" in text
    apart = dict(inside_close, **{"0.01": point(-1500, 100)})
    assert ac.interval_verdict(apart, 1e-4, 1e-2)[1].startswith("differs (M2")
    slow = dict(inside_close, **{"0.01": point(-990, 100, m1=60)})
    assert ac.interval_verdict(slow, 1e-4, 1e-2)[1].startswith("differs (M1")
    one_rep = {"0.6": point(-1000, math.nan), "0.85": point(-1000, math.nan)}
    assert ac.interval_verdict(one_rep, 0.6, 0.85)[1].startswith("not measurable")


def test_eta_c_verdict_c88(ac):
    best_inside = {"0.9": point(-1100, 100), "0.95": point(-1050, 100),
                   "0.99": point(-1000, 100), "1": point(-1300, 100)}  # fmt: skip
    assert ac.eta_c_verdict(best_inside)[1].startswith("reproduced")
    best_at_one = dict(best_inside, **{"1": point(-500, 100)})
    assert ac.eta_c_verdict(best_at_one)[1].startswith("partly")
    spread = dict(best_inside, **{"0.9": point(-2000, 100)})
    assert ac.eta_c_verdict(spread)[1].startswith("differs")


def test_random_init_verdict_c89(ac):
    zero = point(-1000, 100) | {"early_std": 200.0}
    assert ac.random_init_verdict(zero, point(-1050, 100) | {"early_std": 400.0})[1].startswith(
        "reproduced"
    )
    assert ac.random_init_verdict(zero, point(-1050, 100) | {"early_std": 100.0})[1].startswith(
        "partly"
    )
    assert ac.random_init_verdict(zero, point(-3000, 100) | {"early_std": 400.0})[1].startswith(
        "differs"
    )


def test_angle_verdict_c810(ac):
    ok = {"1": point(-1080, 50), "5": point(-1000, 100)}  # 1°'s mean inside 5°'s CI
    assert ac.angle_verdict(ok)[1].startswith("reproduced")
    bad = {"1": point(-1200, 50), "5": point(-1000, 100)}
    assert ac.angle_verdict(bad)[1].startswith("differs")
    assert ac.angle_verdict({"5": point(-1000, 100)})[1].startswith("not measurable")


def test_most_tuning_verdict_c811(ac):
    by_key = {
        "alpha_a": {"0.1": point(-3000, 200, t90=60), "0.3": point(-1000, 100, t90=20)},
        "lam": {"0.6": point(-1000, 100), "0.85": point(-1200, 100)},
        "q": {"0.001": point(-1000, 100), "0.01": point(-1100, 100)},
    }
    text, verdict = ac.most_tuning_verdict(by_key)
    assert verdict == "reproduced (best and worst CIs apart)"
    assert text.startswith("α_a: M2 loss 2000, M1 range 40 trials")
    by_key["lam"]["0"] = point(-5000, 100)
    assert ac.most_tuning_verdict(by_key)[1] == "differs (largest for λ)"
    close = {"alpha_a": {"0.1": point(-1300, 300), "0.3": point(-1000, 300)},
             "q": {"0.001": point(-1000, 100), "0.01": point(-1100, 100)}}  # fmt: skip
    assert "tendency" in ac.most_tuning_verdict(close)[1]


def test_sweep_series_groups_one_at_a_time_points_by_the_key_they_vary(ac, tmp_path):
    """The base point (first in sweep.json) belongs to every key's series; a point enters
    the series of the one key in which it differs from the base; unfinished points and
    points of another fingerprint are left out."""
    sweep = tmp_path / ac.SWEEP_NAME
    base = {"q": "0.001", "lam": "0.6"}
    points = [
        ("base", base, "f0", 3),
        ("q1", base | {"q": "0.01"}, "f1", 3),
        ("lam1", base | {"lam": "0.85"}, "f2", 3),
        ("lam2", base | {"lam": "0.3"}, "f3", 0),  # nothing finished yet
        ("lam3", base | {"lam": "0"}, "f4", 2),  # files of another configuration
    ]
    record = {"keys": ["q", "lam"], "points": []}
    for folder, values, fp, done in points:
        d = sweep / "vac-lstd" / folder
        d.mkdir(parents=True)
        stored = "stale" if folder == "lam3" else fp
        conf = {"kind": "learn", "trials": 4}
        (d / "run.json").write_text(json.dumps({"fingerprint": stored, "configuration": conf}))
        for r in range(done):
            write_rep(d, r, stored, 4)
        record["points"].append({"values": values, "folder": f"vac-lstd/{folder}",
                                 "fingerprint": fp})  # fmt: skip
    (sweep / "sweep.json").write_text(json.dumps(record))
    series = ac.sweep_series(tmp_path)
    assert sorted(series) == ["lam", "q"]
    assert sorted(series["q"]) == ["0.001", "0.01"]
    assert sorted(series["lam"]) == ["0.6", "0.85"]
    assert series["q"]["0.001"] is series["lam"]["0.6"]  # the base point, measured once
    assert series["lam"]["0.85"]["n"] == 3 and series["lam"]["0.85"]["trials"] == 4
    assert ac.sweep_series(tmp_path / "absent") is None


def test_m6_counts_the_diverged_column_the_return_rule_and_failures(ac):
    ok = -1000.0 + np.arange(40.0)[None, :]  # learning: no two returns alike
    below = ok.copy()
    below[0, 20:32] = -6000.0  # 12 trials below the zero-action return after trial 10
    frozen = ok.copy()
    frozen[0, 25:36] = -2000.0  # 11 identical returns: a saturated policy
    ret = np.vstack([ok, below, frozen, ok])
    assert ac.m6(ret, 0) == pytest.approx(2 / 4)
    assert ac.m6(ret, 1) == pytest.approx(3 / 5)  # a failed repetition counts as diverged
    column = np.zeros((4, 40))
    column[3, 30:] = 1  # the agent's ϑ ran away in the last repetition
    assert ac.m6(ret, 0, column) == pytest.approx(3 / 4)
