"""Record and compare the learning curves of the actor-critic agents (issue 18's identity check).

    python scripts/ac_curves.py record DIR [--trials 30] [--cases sac,vac-lstd]
    python scripts/ac_curves.py compare DIR_BEFORE DIR_AFTER

``record`` runs one repetition (seed 0) of every actor-critic case on both tasks and writes
one CSV per case with every learning row except ``wall_s``, plus the final actor parameters
ϑ (``.theta.npy``), so that the comparison also sees differences the returns hide.
``compare`` reports, per case, whether everything is bit-identical and otherwise the largest
relative difference of the returns and of ϑ; it exits with 1 if any case differs.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

from lrsel.agents import agent_class
from lrsel.experiment import ROW_COLUMNS, RunConfig, new_agent, repetition
from lrsel.spec import load_spec

TASKS = ("pendulum-swingup", "arm-regulator")
CASES = {
    "sac": ("sac", {}),
    "sac-lstd": ("sac", {"critic": "lstd"}),
    "vac-lstd": ("vac-lstd", {}),
    "nac-lstd": ("nac-lstd", {}),
    "vac-td": ("vac-td", {}),
    "nac-td": ("nac-td", {}),
}
FIELDS = [c for c in ROW_COLUMNS if c != "wall_s"]


def record(out: Path, trials: int, cases: list[str]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for task in TASKS:
        for case in cases:
            agent, over = CASES[case]
            params = agent_class(agent).resolve_params(load_spec(task), over)
            config = RunConfig(task, agent, params, trials=trials, seed=0)
            learner = new_agent(config, 0)
            result = repetition(config, 0, agent=learner)
            rows = [dict(zip(ROW_COLUMNS, r, strict=True)) for r in result.rows]
            path = out / f"{task}--{case}.csv"
            with path.open("w", newline="") as f:
                writer = csv.DictWriter(f, FIELDS, extrasaction="ignore")
                writer.writeheader()
                for row in rows:
                    writer.writerow({k: repr(row[k]) for k in FIELDS})
            theta = np.asarray(learner.actor_parameters(), dtype=float)
            np.save(out / f"{task}--{case}.theta.npy", theta)
            print(f"{path.name}: {len(rows)} trials, last return {rows[-1]['return']:.6g}")


def _read(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def _max_rel(a: np.ndarray, b: np.ndarray) -> float:
    scale = np.maximum(np.abs(a), np.abs(b))
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.where(scale > 0, np.abs(a - b) / scale, 0.0)
    return float(np.nanmax(rel)) if rel.size else 0.0


def compare(before: Path, after: Path) -> int:
    bad = 0
    for path in sorted(before.glob("*.csv")):
        other = after / path.name
        if not other.exists():
            print(f"{path.stem:<34} missing in {after}")
            bad += 1
            continue
        a, b = _read(path), _read(other)
        ta = np.load(path.with_suffix(".theta.npy"))
        tb = np.load(other.with_suffix(".theta.npy"))
        same = a == b and ta.shape == tb.shape and bool(np.array_equal(ta, tb))
        if same:
            print(f"{path.stem:<34} identical ({len(a)} trials, ϑ bit for bit)")
            continue
        bad += 1
        ra = np.array([float(r["return"]) for r in a])
        rb = np.array([float(r["return"]) for r in b])
        k = min(ra.size, rb.size)
        first = next((i for i in range(k) if a[i] != b[i]), k)
        print(
            f"{path.stem:<34} DIFFERS from trial {first + 1}: returns max rel "
            f"{_max_rel(ra[:k], rb[:k]):.3g}, ϑ max rel "
            f"{_max_rel(ta, tb) if ta.shape == tb.shape else float('nan'):.3g}"
        )
    return 1 if bad else 0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="cmd", required=True)
    rec = sub.add_parser("record")
    rec.add_argument("out", type=Path)
    rec.add_argument("--trials", type=int, default=30)
    rec.add_argument("--cases", default=",".join(CASES))
    cmp_ = sub.add_parser("compare")
    cmp_.add_argument("before", type=Path)
    cmp_.add_argument("after", type=Path)
    args = parser.parse_args()
    if args.cmd == "record":
        record(args.out, args.trials, args.cases.split(","))
    else:
        sys.exit(compare(args.before, args.after))


if __name__ == "__main__":
    main()
