"""Run-time overhead of recording to rerun (``--rerun FILE.rrd``) against the same run without.

Two measurements, both in this one run of the script so the machine's load is shared:

* in-process: ``run_repetition`` with and without a ``RerunRecorder`` on a file sink (default
  heat-map schedule, ``--rerun-every auto``), alternating, best of ``--repeats``; besides the
  wall-time difference (noisy on a busy machine), the time spent inside the recorder's
  callbacks ("in recorder", maps included) as a share of the recorded run, which does not
  depend on what else the machine runs (rerun's own batcher thread is not in it);
* the command: ``lrsel run TASK --agent A --trials N --quiet`` with and without
  ``--rerun FILE.rrd`` (process start-up included, the same in both).

Single-threaded BLAS, as in the runner's workers. The goal is an overhead under 10 %.

    python scripts/bench_rerun.py [--trials 200] [--repeats 2] [--no-cli]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from lrsel.agents import agent_class  # noqa: E402
from lrsel.experiment import RunConfig, RunObserver, run_repetition  # noqa: E402
from lrsel.inspect.recording import RerunRecorder  # noqa: E402
from lrsel.inspect.sinks import Sink  # noqa: E402
from lrsel.spec import load_spec  # noqa: E402

CASES = [("pendulum-swingup", "vgbp-lstd"), ("arm-regulator", "vgbp-llr")]


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


class Timed(RunObserver):
    """Forwards to ``inner`` and sums the wall time spent in its callbacks, s."""

    def __init__(self, inner: RunObserver) -> None:
        self.inner, self.seconds = inner, 0.0

    def _call(self, fn, *args) -> None:
        t0 = time.perf_counter()
        fn(*args)
        self.seconds += time.perf_counter() - t0

    def start(self, *args) -> None:
        self._call(self.inner.start, *args)

    def end_trial(self, *args) -> None:
        self._call(self.inner.end_trial, *args)

    def close(self) -> None:
        self._call(self.inner.close)


def in_process(task: str, agent: str, trials: int, repeats: int, folder: Path) -> None:
    params = agent_class(agent).resolve_params(load_spec(task), {})
    config = RunConfig(task, agent, params, trials=trials)
    plain, recorded, inside, recorder = [], [], [], None
    for i in range(repeats):
        plain.append(timed(lambda: run_repetition(config, 0)))
        recorder = RerunRecorder(Sink("file", str(folder / f"{task}-{i}.rrd")))
        observer = Timed(recorder)
        recorded.append(timed(lambda o=observer: run_repetition(config, 0, observer=o)))
        inside.append(observer.seconds / recorded[-1])
    a, b = min(plain), min(recorded)
    size = (folder / f"{task}-0.rrd").stat().st_size / 1e6
    print(
        f"{task:<18} {agent:<10} {a:>8.2f} {b:>9.2f} {100 * (b / a - 1):>+8.1f}% "
        f"{100 * min(inside):>8.1f}% {len(recorder.map_trials):>5} "
        f"{100 * recorder.map_seconds / b:>6.1f}% {size:>7.1f}"
    )


def command(task: str, agent: str, trials: int, repeats: int, folder: Path) -> None:
    base = [sys.executable, "-m", "lrsel.cli", "run", task, "--agent", agent]
    base += ["--trials", str(trials), "--quiet"]
    env = {**os.environ, "MUJOCO_GL": "disable"}
    plain, recorded = [], []
    for i in range(repeats):
        for extra, times in (([], plain), (["--rerun", str(folder / f"cli-{i}.rrd")], recorded)):
            out = ["--out", str(folder / f"out-{len(plain)}-{len(recorded)}")]
            run = [*base, *out, *extra]
            times.append(
                timed(lambda run=run: subprocess.run(run, env=env, check=True, capture_output=True))
            )
    a, b = min(plain), min(recorded)
    cmd = f"lrsel run {task} --agent {agent} --trials {trials} --quiet [--rerun FILE.rrd]"
    print(f"{cmd}: {a:.2f} s without, {b:.2f} s with, overhead {100 * (b / a - 1):+.1f}%")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=200, help="trials per run")
    parser.add_argument("--repeats", type=int, default=2, help="alternating runs per condition")
    parser.add_argument("--no-cli", action="store_true", help="skip the command measurement")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        print(f"{args.trials} trials, best of {args.repeats}; wall times in s")
        print(
            f"{'task':<18} {'agent':<10} {'plain':>8} {'recorded':>9} {'overhead':>9} "
            f"{'in recorder':>11} {'maps':>5} {'maps %':>7} {'MB':>7}"
        )
        for task, agent in CASES:
            in_process(task, agent, args.trials, args.repeats, folder)
        if not args.no_cli:
            command(*CASES[0], args.trials, args.repeats, folder)


if __name__ == "__main__":
    main()
