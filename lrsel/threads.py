"""Single-threaded BLAS for lrsel's own work, without touching the user's global settings.

The agents' linear algebra is small (LLR fits of 30-80 rows, 400×400 LSTD solves): a BLAS
thread pool costs more in start-up and, on a loaded machine, in waiting for a busy core than
it gains. Measured on the shared 2-core machine: one 400×400 ``lu_factor`` took 57 ms with
the default two OpenBLAS threads instead of 2 ms with one, and a repetition run from the
Python API was 4× slower than under the CLI, whose worker processes start with
``OPENBLAS_NUM_THREADS=1``. The CLI also relies on one thread for results that do not depend
on the number of workers (threaded BLAS may round differently).

:func:`single_threaded_blas` limits every BLAS/OpenMP pool loaded in the process to one
thread for the duration of a call (``threadpoolctl``) and restores the previous limits on
return, also on errors. While it is active the limit is process-wide: BLAS calls made by
other threads of the same process run single-threaded too.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import ParamSpec, TypeVar

from threadpoolctl import threadpool_limits

__all__ = ["single_threaded_blas"]

P = ParamSpec("P")
R = TypeVar("R")


def single_threaded_blas(func: Callable[P, R]) -> Callable[P, R]:
    """Decorator: run ``func`` with one BLAS/OpenMP thread, restoring the limits after.

    Entering and leaving costs about 0.2 ms (threadpoolctl inspects the loaded libraries),
    so wrap whole units of work (a repetition), not single steps.
    """

    @functools.wraps(func)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        with threadpool_limits(limits=1):
            return func(*args, **kwargs)

    return wrapper
