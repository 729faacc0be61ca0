"""The job runner under ``lrsel run``, ``lrsel mismatch`` (and sweeps): one pool, one unit.

A ``Job`` is one repetition of one ``Run`` (``lrsel.runs``: a configuration, its folder and
its kind: ``learn``, ``learn-save-agent``, or ``evaluate`` the agent that repetition of
``run.trained`` saved). ``JobRunner.run(jobs)``

* refuses, before creating anything, a folder that holds another configuration; then
  creates the folders and their ``run.json``;
* skips finished repetitions (their files are not touched) and runs the others on a
  backend, at most ``backend.capacity`` at a time, an evaluation once its agent exists;
* writes each repetition's files in the main process as soon as it finishes (workers never
  touch the output folders; agents travel as bytes);
* a repetition that fails (``RepetitionFailed``: unstable physics, a non-finite value in
  the agent; or any error in its worker) gets one line on stderr and ``rep-RRR.failed.json``;
  the others go on, and jobs that need it fail too;
* on SIGINT or SIGTERM cancels what is queued, ends the running workers within seconds and
  raises ``RunStopped`` (what was kept); a second signal exits at once. A full disk (or any
  other error writing results) stops the same way;
* shows one progress bar over all trials.

Backends: ``LocalBackend`` (default) is a spawn-context process pool whose workers run with
single-threaded BLAS (results do not depend on ``--workers``), ignore SIGINT (the main
process ends them) and exit by themselves within a second when the main process is gone,
even after a SIGKILL. Another backend (e.g. Ray) provides the same methods and runs
``execute``; it needs no shared file system.
"""

from __future__ import annotations

import logging
import os
import signal
import sys
import tempfile
import threading
import time
import traceback
import warnings
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from lrsel.agents import agent_class
from lrsel.errors import RepetitionFailed
from lrsel.experiment import new_agent, repetition, run_config_record, variant_effects
from lrsel.runs import Run, check_folder, claim_folder, write_failure, write_repetition

__all__ = [
    "Backend",
    "Job",
    "JobResult",
    "JobRunner",
    "LocalBackend",
    "Outcome",
    "RunStopped",
    "execute",
]


@dataclass(frozen=True, eq=False)
class Job:
    """Repetition ``rep`` of ``run``; ``observer_factory`` (picklable, no arguments) builds
    a ``RunObserver`` in the worker (e.g. the rerun recorder)."""

    run: Run
    rep: int
    observer_factory: Callable | None = None

    @property
    def key(self) -> tuple[str, int]:
        return str(self.run.out), self.rep

    @property
    def needs(self) -> tuple[str, int] | None:
        """The job whose saved agent this one evaluates."""
        trained = self.run.trained
        return None if trained is None else (str(trained.out), self.rep)

    @property
    def label(self) -> str:
        return f"{self.run.out}/rep-{self.rep:03d}"


@dataclass
class JobResult:
    rows: list[tuple]
    record: dict[str, Any]
    agent: bytes | None = None  # the learned agent (kind learn-save-agent), as Agent.save writes it
    evaluations: list[tuple] = field(default_factory=list)  # greedy evaluation rows


def execute(job: Job, trained_agent: bytes | None = None, on_trial=None) -> JobResult:
    """Run one job in this process (what a backend's worker calls). ``trained_agent``: the
    bytes of the agent an ``evaluate`` job uses."""
    run, rep = job.run, job.rep
    config = run.config
    record = run_config_record(config, rep) | {"kind": run.kind, "fingerprint": run.fingerprint}
    if run.kind == "evaluate":
        agent = _agent_from_bytes(config.agent, trained_agent)
        agent.greedy = True
        agent.bind_variant(variant_effects(config))  # e.g. a predictor's delay on this variant
    else:
        agent = new_agent(config, rep)
    observer = None if job.observer_factory is None else job.observer_factory()
    result = repetition(config, rep, on_trial=on_trial, observer=observer, agent=agent)
    blob = _agent_to_bytes(agent) if run.kind == "learn-save-agent" else None
    return JobResult(result.rows, record, blob, result.evaluations)


def _agent_to_bytes(agent) -> bytes:
    with tempfile.TemporaryDirectory(prefix="lrsel-agent-") as tmp:
        path = Path(tmp) / "agent"
        agent.save(path)
        return path.read_bytes()


def _agent_from_bytes(name: str, blob: bytes | None):
    if blob is None:
        raise ValueError("an evaluate job needs the trained agent")
    with tempfile.TemporaryDirectory(prefix="lrsel-agent-") as tmp:
        path = Path(tmp) / "agent"
        path.write_bytes(blob)
        return agent_class(name).load(path)


class Backend(Protocol):
    """Where jobs run. ``capacity``: jobs that run at once (the runner never queues more)."""

    capacity: int

    def submit(self, job: Job, trained_agent: bytes | None) -> Future:
        """Start ``execute(job, trained_agent, ...)``; the future yields a ``JobResult``."""

    def trials_done(self) -> int:
        """Trials finished (in any job) since the last call, for the progress bar."""

    def stop(self) -> None:
        """Cancel everything and end running jobs within seconds; ``submit`` may follow."""

    def kill(self) -> None:
        """End everything now, without waiting (the process is about to exit)."""

    def close(self) -> None:
        """All jobs are done: release the workers."""


# -- the local process pool ------------------------------------------------------------
# Workers run with single-threaded BLAS so that a result does not depend on the number of
# workers (threaded BLAS may round differently). Set before the workers start.
_WORKER_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
_PARENT_POLL_S = 0.5
_progress_queue = None


def _init_worker(queue, parent: int) -> None:
    global _progress_queue
    _progress_queue = queue
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the main process decides and ends us
    # A diverging repetition is reported in one line by the runner (RepetitionFailed); the
    # warnings on the way there (dm_control's "simulation is unstable", numpy's "invalid
    # value") would only bury it.
    logging.getLogger("absl").setLevel(logging.ERROR)
    warnings.simplefilter("ignore", RuntimeWarning)
    threading.Thread(target=_exit_with_parent, args=(parent,), daemon=True).start()


def _exit_with_parent(parent: int) -> None:
    """End this worker once its parent is gone (it is then re-parented): a pool worker
    would otherwise wait for work forever after the main process was killed."""
    while os.getppid() == parent:
        time.sleep(_PARENT_POLL_S)
    os._exit(1)


def _trial_done() -> None:
    _progress_queue.put(1)


def _execute_in_worker(job: Job, trained_agent: bytes | None) -> JobResult:
    return execute(job, trained_agent, _trial_done if _progress_queue is not None else None)


class LocalBackend:
    """A spawn-context ``ProcessPoolExecutor`` of ``workers`` processes (default: all cores),
    started on the first ``submit``."""

    def __init__(self, workers: int | None = None) -> None:
        self.capacity = max(1, workers or os.cpu_count() or 1)
        self._pool = None
        self._queue = None
        self._workers: list = []  # the pool's processes, also while it shuts down

    def submit(self, job: Job, trained_agent: bytes | None) -> Future:
        if self._pool is None:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            os.environ.update(_WORKER_ENV)
            ctx = mp.get_context("spawn")
            self._queue = ctx.Queue()
            self._pool = ProcessPoolExecutor(
                self.capacity, ctx, initializer=_init_worker, initargs=(self._queue, os.getpid())
            )
        return self._pool.submit(_execute_in_worker, job, trained_agent)

    def trials_done(self) -> int:
        n = 0
        if self._queue is not None:
            while not self._queue.empty():
                n += self._queue.get_nowait()
        return n

    def _processes(self) -> list:
        """The pool's worker processes (a private attribute of ``ProcessPoolExecutor``,
        stable since Python 3.3; 3.14 adds ``terminate_workers``)."""
        found = (getattr(self._pool, "_processes", None) or {}).values()
        self._workers = list({id(p): p for p in (*self._workers, *found)}.values())
        return self._workers

    def stop(self) -> None:
        if self._pool is None:
            return
        processes = self._processes()
        manager = getattr(self._pool, "_executor_manager_thread", None)
        self._pool.shutdown(wait=False, cancel_futures=True)
        for p in processes:
            p.terminate()
        deadline = time.monotonic() + 3.0
        for p in processes:
            p.join(max(0.0, deadline - time.monotonic()))
            if p.is_alive():
                p.kill()
        # Let the pool's manager thread see its workers gone and close down now: left to the
        # interpreter's exit, its closing races with the exit hook that wakes it (CPython
        # 3.11: "Bad file descriptor" in concurrent.futures' _python_exit).
        if manager is not None:
            manager.join(max(0.5, deadline - time.monotonic()))
        self._pool, self._workers = None, []

    def kill(self) -> None:
        for p in self._processes():
            if p.is_alive():
                p.kill()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None


# -- the runner ------------------------------------------------------------------------
class RunStopped(Exception):
    """The runner stopped before the end (a signal, or results that could not be written):
    finished repetitions are kept, and running the same command again continues."""

    def __init__(self, reason: str, code: int, kept: int, total: int) -> None:
        super().__init__(reason)
        self.reason, self.code, self.kept, self.total = reason, code, kept, total


@dataclass
class Outcome:
    """What ``JobRunner.run`` did: jobs ``skipped`` (finished before), ``finished`` now, and
    ``failures`` (job key → one-line reason)."""

    total: int
    skipped: int = 0
    finished: int = 0
    failures: dict[tuple[str, int], str] = field(default_factory=dict)


class _Stop(Exception):
    def __init__(self, reason: str, code: int) -> None:
        super().__init__(reason)
        self.reason, self.code = reason, code


def _say(message: str) -> None:
    from tqdm import tqdm

    tqdm.write(f"lrsel: {message}", file=sys.stderr)


class JobRunner:
    """Runs jobs (see the module docstring). ``workers``: size of the default
    ``LocalBackend`` (at most the number of jobs to run); ``backend`` replaces it."""

    def __init__(
        self,
        workers: int | None = None,
        progress: bool = True,
        desc: str = "",
        backend: Backend | None = None,
    ) -> None:
        self.workers, self.progress, self.desc = workers, progress, desc
        self.backend = backend
        self._signal: int | None = None

    @staticmethod
    def runs(jobs: Iterable[Job]) -> list[Run]:
        """The distinct runs of ``jobs`` (and the runs they evaluate), in order."""
        seen: dict[str, Run] = {}
        for job in jobs:
            for run in (job.run.trained, job.run):
                if run is not None and seen.setdefault(str(run.out), run) is not run:
                    if seen[str(run.out)].fingerprint != run.fingerprint:
                        raise ValueError(f"two configurations would share the folder {run.out}")
        return list(seen.values())

    @classmethod
    def check(cls, jobs: Iterable[Job]) -> None:
        """``UserError`` if any job's folder holds another configuration or cannot be
        written; creates nothing."""
        for run in cls.runs(jobs):
            check_folder(run.out, run.fingerprint, run.configuration)

    def run(self, jobs: list[Job]) -> Outcome:
        """Run the jobs that are not finished; raise ``RunStopped`` if stopped early."""
        self.check(jobs)
        for run in self.runs(jobs):
            claim_folder(run.out, run.fingerprint, run.configuration)
        outcome = Outcome(len(jobs))
        done: set[tuple[str, int]] = set()
        todo = []
        for job in jobs:
            status = job.run.status(job.rep)
            if status == "finished":
                done.add(job.key)
            else:
                if status == "stale":
                    _say(f"{job.label} holds files of another configuration: running it again")
                todo.append(job)
        outcome.skipped = len(jobs) - len(todo)
        if outcome.skipped and todo:
            _say(f"continuing: {outcome.skipped} of {len(jobs)} repetitions are finished")
        if not todo:
            _say(f"all {len(jobs)} repetitions are finished: nothing to run")
            return outcome
        for run in self.runs(jobs):  # finished runs that are only evaluated
            done.update((str(run.out), r) for r in run.finished_reps())
        backend = self.backend or LocalBackend(min(self.workers or os.cpu_count() or 1, len(todo)))
        bar = self._bar(jobs, todo)
        try:
            with self._signals(backend):
                try:
                    self._loop(backend, todo, done, outcome, bar)
                except _Stop as stop:
                    backend.stop()
                    kept = outcome.skipped + outcome.finished
                    raise RunStopped(stop.reason, stop.code, kept, len(jobs)) from None
                except BaseException:
                    backend.stop()
                    raise
        finally:
            if bar is not None:
                bar.close()
        backend.close()
        return outcome

    def _bar(self, jobs: list[Job], todo: list[Job]):
        if not self.progress:
            return None
        from tqdm import tqdm

        total = sum(j.run.config.trials for j in jobs)
        initial = total - sum(j.run.config.trials for j in todo)
        return tqdm(total=total, initial=initial, unit="trial", desc=self.desc or None)

    def _loop(self, backend: Backend, todo: list[Job], done: set, outcome: Outcome, bar) -> None:
        waiting = list(todo)
        running: dict[Future, Job] = {}
        failed: set[tuple[str, int]] = set()
        while waiting or running:
            for job in list(waiting):
                if len(running) >= backend.capacity:
                    break
                if job.needs is not None and job.needs in failed:
                    waiting.remove(job)
                    self._fail(job, outcome, failed, "not run: the repetition it evaluates failed")
                elif job.needs is None or job.needs in done:
                    waiting.remove(job)
                    running[backend.submit(job, self._trained_agent(job))] = job
            if not running:  # what is left waits for a job that is not among these
                for job in waiting:
                    self._fail(job, outcome, failed, f"not run: {job.needs[0]} is not finished")
                return
            finished, _ = wait(running, timeout=0.2, return_when=FIRST_COMPLETED)
            trials = backend.trials_done()
            if bar is not None and trials:
                bar.update(trials)
            broken = False
            for future in finished:
                job = running.pop(future)
                broken |= self._collect(future, job, done, failed, outcome)
            if broken:  # the pool lost a worker: the jobs it was running are lost too
                for job in running.values():
                    self._fail(job, outcome, failed, _DIED)
                running.clear()
                backend.stop()
            if self._signal is not None:
                name = signal.Signals(self._signal).name
                raise _Stop(f"interrupted ({name})", 128 + self._signal)

    @staticmethod
    def _trained_agent(job: Job) -> bytes | None:
        return None if job.needs is None else job.run.trained.path(job.rep, ".agent").read_bytes()

    def _collect(self, future: Future, job: Job, done: set, failed: set, outcome: Outcome) -> bool:
        """Write a finished job's files or record its failure; True if the pool broke."""
        try:
            result = future.result()
        except RepetitionFailed as exc:
            self._fail(job, outcome, failed, str(exc))
            return False
        except BrokenProcessPool:
            self._fail(job, outcome, failed, _DIED)
            return True
        except Exception as exc:  # a bug or an environment problem in the worker
            details = "".join(traceback.format_exception(exc))
            reason = f"repetition {job.rep} failed: {type(exc).__name__}: {exc}"
            self._fail(
                job, outcome, failed, f"{reason} (details in {job.label}.failed.json)", details
            )
            return False
        try:
            write_repetition(
                job.run, job.rep, result.rows, result.record, result.agent, result.evaluations
            )
        except OSError as exc:
            raise _Stop(f"cannot write {exc.filename or job.label}: {exc.strerror}", 1) from None
        done.add(job.key)
        outcome.finished += 1
        return False

    def _fail(
        self, job: Job, outcome: Outcome, failed: set, reason: str, details: str = ""
    ) -> None:
        failed.add(job.key)
        outcome.failures[job.key] = reason
        _say(f"{job.run.out}: {reason}")
        try:
            write_failure(job.run, job.rep, reason, details)
        except OSError as exc:
            raise _Stop(f"cannot write {exc.filename or job.label}: {exc.strerror}", 1) from None

    @contextmanager
    def _signals(self, backend: Backend):
        """SIGINT/SIGTERM: the first stops the loop (it raises ``_Stop``), a second ends the
        process at once. Only the main thread can install handlers; elsewhere: none."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return

        def again(signum, frame):
            backend.kill()
            os._exit(128 + signum)

        def first(signum, frame):
            self._signal = signum
            signal.signal(signal.SIGINT, again)
            signal.signal(signal.SIGTERM, again)

        self._signal = None
        previous = {s: signal.signal(s, first) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)


_DIED = "its worker process died (killed, or out of memory)"
