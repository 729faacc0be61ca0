"""Speed-up of a sweep on 2 workers over 1 (a benchmark, not a test; issue goal >= 1.8x).

The same sweep — VGBP-LSTD on the pendulum, 8 points (λ = 0, 0.1, ..., 0.7) × 2
repetitions of ``--trials`` trials — runs from scratch in a fresh folder once with
``--workers 1`` and once with ``--workers 2`` (local backend, or ``--backend ray``); the
wall time of each (pool start-up included), the cores it kept busy (CPU seconds of the
process and its workers over the wall time) and the speed-up are printed. The curves of both
runs are compared too: they must be identical. On a shared machine the result depends on how
many cores are free: the load average is printed beside it.

    python scripts/bench_sweep.py [--trials 60] [--backend local|ray]
"""

from __future__ import annotations

import argparse
import csv
import os
import resource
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


def _cpu() -> float:
    """CPU seconds of this process and of its finished children (the pool's workers)."""
    own, kids = (
        resource.getrusage(resource.RUSAGE_SELF),
        resource.getrusage(resource.RUSAGE_CHILDREN),
    )
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def timed(sweep: Sweep, out: Path, workers: int, backend: str) -> tuple[float, float]:
    """(wall seconds, CPU seconds) of the sweep (local backend: the workers' CPU counts)."""
    t0, c0 = time.perf_counter(), _cpu()
    run_sweep(
        sweep, out, workers=workers, progress=False,
        backend=lambda: make_backend(backend, workers),
    )  # fmt: skip
    return time.perf_counter() - t0, _cpu() - c0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=60)
    parser.add_argument("--backend", default="local", choices=("local", "ray"))
    args = parser.parse_args()
    sweep = Sweep(
        "pendulum-swingup", ("vgbp-lstd",), grid={"lam": LAMBDAS}, reps=2, trials=args.trials
    )
    with tempfile.TemporaryDirectory(prefix="lrsel-bench-sweep-") as tmp:
        load = os.getloadavg()[0]
        (one, cpu1), (two, cpu2) = (
            timed(sweep, Path(tmp) / name, n, args.backend) for name, n in (("one", 1), ("two", 2))
        )
        same = curves(Path(tmp) / "one") == curves(Path(tmp) / "two")
        load = max(load, os.getloadavg()[0])
    print(
        f"8 points x 2 reps x {args.trials} trials, {args.backend} backend: "
        f"1 worker {one:.1f} s wall ({cpu1 / one:.2f} cores busy), 2 workers {two:.1f} s "
        f"({cpu2 / two:.2f} cores busy), speed-up {one / two:.2f}x (goal >= 1.8x); "
        f"identical curves: {same}; load average up to {load:.1f} on {os.cpu_count()} cores"
    )


if __name__ == "__main__":
    main()
