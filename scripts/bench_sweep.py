"""Speed-up of a sweep on 2 workers over 1 (a benchmark, not a test; issue goal >= 1.8x).

The same sweep — VGBP-LSTD on the pendulum, 8 points (λ = 0, 0.1, ..., 0.7) × 2
repetitions of ``--trials`` trials — runs from scratch in a fresh folder once with
``--workers 1`` and once with ``--workers 2`` (local backend, or ``--backend ray``); the
wall time of each (pool start-up included) and the speed-up are printed. The curves of both
runs are compared too: they must be identical. On a shared machine the result depends on how
many cores are free: the load average is printed beside it.

    python scripts/bench_sweep.py [--trials 30] [--backend local|ray]
"""

from __future__ import annotations

import argparse
import csv
import os
import tempfile
import time
from pathlib import Path

from lrsel.ray_backend import make_backend
from lrsel.sweep import Sweep, run_sweep

LAMBDAS = tuple(f"{0.1 * i:.1f}" for i in range(8))


def curves(out: Path) -> dict[str, list]:
    result = {}
    for path in sorted(out.glob("*/*/rep-*.csv")):
        with open(path) as f:
            result[str(path.relative_to(out))] = [
                {k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(f)
            ]
    return result


def timed(sweep: Sweep, out: Path, workers: int, backend: str) -> float:
    t0 = time.perf_counter()
    run_sweep(
        sweep, out, workers=workers, progress=False,
        backend=lambda: make_backend(backend, workers),
    )  # fmt: skip
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=30)
    parser.add_argument("--backend", default="local", choices=("local", "ray"))
    args = parser.parse_args()
    sweep = Sweep(
        "pendulum-swingup", ("vgbp-lstd",), grid={"lam": LAMBDAS}, reps=2, trials=args.trials
    )
    with tempfile.TemporaryDirectory(prefix="lrsel-bench-sweep-") as tmp:
        load = os.getloadavg()[0]
        one = timed(sweep, Path(tmp) / "one", 1, args.backend)
        two = timed(sweep, Path(tmp) / "two", 2, args.backend)
        same = curves(Path(tmp) / "one") == curves(Path(tmp) / "two")
        load = max(load, os.getloadavg()[0])
    print(
        f"8 points x 2 reps x {args.trials} trials, {args.backend} backend: "
        f"1 worker {one:.1f} s, 2 workers {two:.1f} s, speed-up {one / two:.2f}x "
        f"(goal >= 1.8x); identical curves: {same}; load average up to {load:.1f} "
        f"on {os.cpu_count()} cores"
    )


if __name__ == "__main__":
    main()
