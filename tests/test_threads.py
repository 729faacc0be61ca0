"""lrsel runs its own linear algebra on one BLAS thread and leaves the user's limits alone."""

from __future__ import annotations

import numpy as np
import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from lrsel.agents import agent_class
from lrsel.experiment import RunConfig, run_repetition
from lrsel.spec import load_spec
from lrsel.threads import single_threaded_blas


def blas_threads() -> list[int]:
    return [pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"]


def test_single_threaded_inside_and_restored_after_also_on_errors():
    @single_threaded_blas
    def work(fail: bool) -> list[int]:
        np.linalg.solve(np.eye(50) * 2.0, np.ones(50))  # BLAS is loaded and used
        if fail:
            raise RuntimeError("boom")
        return blas_threads()

    with threadpool_limits(limits=2):  # the user's own setting
        before = blas_threads()
        assert work(False) == [1] * len(before)
        assert blas_threads() == before
        with pytest.raises(RuntimeError):
            work(True)
        assert blas_threads() == before
    assert work.__name__ == "work" and work.__wrapped__ is not None


def test_run_repetition_runs_the_agent_single_threaded():
    spec = load_spec("pendulum-swingup")
    seen: list[list[int]] = []

    class Probe(agent_class("zero")):
        def act(self, s: np.ndarray) -> np.ndarray:
            seen.append(blas_threads())
            return super().act(s)

    agent = Probe(spec, {}, np.random.default_rng(0))
    with threadpool_limits(limits=2):
        before = blas_threads()
        run_repetition(RunConfig("pendulum-swingup", "zero", {}, trials=1), 0, agent=agent)
        assert blas_threads() == before
    assert seen and all(threads == [1] * len(before) for threads in seen)
