"""The Ray backend of the job runner: every job a Ray task (``pip install 'lrsel[ray]'``).

``RayBackend`` provides ``lrsel.jobs.Backend``: ``submit`` starts ``lrsel.jobs.execute`` as
a Ray task (one CPU each, no retries) on a local Ray instance started here (``workers``
CPUs, default all cores) or on the running cluster at ``address``. The runner in the main
process writes the results, so the nodes need lrsel installed (the same version, for the
same results) but no shared file system; jobs and agents travel through Ray's object store.

Results equal the local backend's bit for bit: a job is the same ``execute`` call with the
same seeds, and it runs with single-threaded BLAS there too (``run_repetition`` limits the
BLAS pools; the workers also start with ``OPENBLAS_NUM_THREADS=1``).

Progress: every finished trial is put on a ``ray.util.queue.Queue`` (an actor) that
``trials_done`` drains. ``stop``/``kill`` cancel every task (``force=True`` ends the worker
process); ``close`` shuts down a Ray instance this backend started, not a cluster's.
"""

from __future__ import annotations

import os
from concurrent.futures import Future
from typing import Any

from lrsel.errors import UserError
from lrsel.jobs import _WORKER_ENV, Job, JobResult, execute

__all__ = ["RayBackend", "make_backend", "ray_available"]

BACKENDS = ("local", "ray")
_MISSING = "--backend ray needs Ray, which is not installed: pip install 'lrsel[ray]'"


def ray_available() -> bool:
    try:
        import ray  # noqa: F401
    except ImportError:
        return False
    return True


def _import_ray():
    try:
        import ray
    except ImportError:
        raise UserError(_MISSING) from None
    return ray


def _run_job(job: Job, trained_agent: bytes | None, queue) -> JobResult:
    """The body of a Ray task: ``execute`` with each trial reported on ``queue``."""
    import logging
    import warnings

    logging.getLogger("absl").setLevel(logging.ERROR)
    warnings.simplefilter("ignore", RuntimeWarning)

    def on_trial() -> None:
        queue.put_nowait(1)

    return execute(job, trained_agent, on_trial if queue is not None else None)


class RayBackend:
    """Jobs as Ray tasks (see the module docstring). ``workers``: jobs at once (default:
    the CPUs of the Ray instance); ``address``: a running cluster (``ray://HOST:10001`` or
    ``HOST:6379``; default: start a local instance of ``workers`` CPUs)."""

    def __init__(self, workers: int | None = None, address: str | None = None) -> None:
        ray = _import_ray()
        self._ray = ray
        self._started = False
        if not ray.is_initialized():
            options: dict[str, Any] = {
                "runtime_env": {"env_vars": dict(_WORKER_ENV)},
                "logging_level": "ERROR",
                "log_to_driver": False,
            }
            if address:
                try:
                    ray.init(address=address, **options)
                except (ConnectionError, RuntimeError, ValueError) as exc:
                    first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
                    raise UserError(f"cannot reach the Ray cluster at {address}: {first}") from None
            else:
                cpus = max(1, workers or os.cpu_count() or 1)
                ray.init(num_cpus=cpus, include_dashboard=False, **options)
            self._started = True
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.capacity = max(1, workers or cpus)
        self._task = ray.remote(num_cpus=1, max_retries=0)(_run_job)
        self._queue = None
        self._refs: dict[Future, Any] = {}

    def _progress_queue(self):
        if self._queue is None:
            from ray.util.queue import Queue

            self._queue = Queue(actor_options={"num_cpus": 0})
        return self._queue

    def submit(self, job: Job, trained_agent: bytes | None) -> Future:
        ref = self._task.remote(job, trained_agent, self._progress_queue())
        outer: Future = Future()
        ray = self._ray

        def done(inner: Future) -> None:
            self._refs.pop(outer, None)
            try:
                outer.set_result(inner.result())
            except ray.exceptions.RayTaskError as exc:  # the job's own error, unwrapped
                cause = getattr(exc, "cause", None)
                outer.set_exception(cause if isinstance(cause, BaseException) else exc)
            except BaseException as exc:  # noqa: BLE001 - cancelled, worker died, ...
                outer.set_exception(exc)

        self._refs[outer] = ref
        ref.future().add_done_callback(done)
        return outer

    def trials_done(self) -> int:
        if self._queue is None:
            return 0
        n = 0
        while True:
            try:
                n += self._queue.get_nowait()
            except Exception:  # noqa: BLE001 - ray.util.queue.Empty: drained
                return n

    def stop(self) -> None:
        for ref in list(self._refs.values()):
            self._ray.cancel(ref, force=True)
        self._refs.clear()

    def kill(self) -> None:
        self.stop()

    def close(self) -> None:
        self._refs.clear()
        if self._queue is not None:
            self._queue.shutdown()
            self._queue = None
        if self._started:
            self._ray.shutdown()
            self._started = False


def make_backend(name: str, workers: int | None = None, address: str | None = None):
    """The backend called ``name`` (``local`` or ``ray``); ``None`` means the runner's
    default local process pool. ``UserError`` for an unknown name, ``--address`` without
    Ray, or Ray not installed."""
    if name not in BACKENDS:
        raise UserError(f"unknown backend {name!r}; accepted: {', '.join(BACKENDS)}")
    if name == "local":
        if address:
            raise UserError("--address needs --backend ray")
        return None
    return RayBackend(workers, address)
