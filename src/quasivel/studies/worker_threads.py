"""The cap on numba's threads per sweep chunk in a worker process.

Local worker processes and Dask workers share a host's cores: each runs its
chunks with at most its share of numba's threads.  The cap lives in its own
module so that the local pool (:mod:`quasivel.studies.sweep`) and the Dask
backend (:mod:`quasivel.studies.sweep_dask`) both set it without importing each other.
"""

from __future__ import annotations

__all__ = ["limit_worker_threads", "worker_threads"]

#: numba threads per chunk in a worker process; None in the sweep's own process.
_THREAD_CAP: int | None = None


def limit_worker_threads(threads: int | None):
    """Cap numba's threads for every chunk this process runs from now on (None: no cap).

    numba's thread count is per thread, so the cap is applied by each chunk in
    the thread that runs it (a Dask worker runs tasks in a pool of threads).
    Set by the local workers' initializer and by the Dask worker plugin
    :class:`quasivel.studies.sweep_dask.NumbaThreads`.

    Parameters
    ----------
    threads : int or None
        At least 1; more than numba's default count is reduced to it.
    """
    global _THREAD_CAP
    if threads is None:
        _THREAD_CAP = None
        return
    import numba

    _THREAD_CAP = max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS))


def worker_threads() -> int | None:
    """The cap set by :func:`limit_worker_threads` in this process, or None."""
    return _THREAD_CAP
