"""The Dask backend of :func:`quasivel.studies.sweep.run_sweep`: chunks on a distributed cluster.

The chunks go to the workers as tasks (each carries the few kB of the sweep's
context, so a worker that dies loses nothing the scheduler cannot send again);
the results come back as they complete and are written by the calling process
only. A worker killed mid-chunk is replaced by its nanny and the scheduler runs
the chunk again elsewhere. A worker plugin, :class:`NumbaThreads`, caps numba's
threads on every worker (also on one that joins or restarts later), so the
workers of one host share its cores instead of each taking all of them. Every
worker must run the same code on the same kind of CPU as the file records
(:func:`quasivel.studies.sweep_store.process_identity`); a chunk from another is refused.
Imported only when a cluster is given.
"""

from __future__ import annotations

import distributed
from distributed.comm import get_address_host

from . import sweep_store
from ..errors import ConfigError, QuasivelError

__all__ = ["dask_client", "NumbaThreads", "cluster_identity", "run_dask"]

_PLUGIN = "quasivel-numba-threads"


def dask_client(cluster):
    """``(client, owned)`` for a scheduler address, or the given client.

    Parameters
    ----------
    cluster : str or distributed.Client
        ``tcp://host:port`` or a client.

    Raises
    ------
    ConfigError
        The scheduler cannot be reached within 20 s (key ``cluster``).
    """
    if isinstance(cluster, distributed.Client):
        return cluster, False
    try:
        return distributed.Client(cluster, timeout="20s", set_as_default=False), True
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise ConfigError(f"cannot reach the Dask scheduler at {cluster}: {exc}", key="cluster") from None


class NumbaThreads(distributed.WorkerPlugin):
    """Cap numba's threads on a worker to its share of the host's cores.

    A worker with ``t`` task threads on a host whose workers have ``T`` threads
    in all gets ``max(1, cores // T)`` numba threads per chunk (``cores``:
    numba's default thread count there, which ``NUMBA_NUM_THREADS`` sets).
    The cap is applied in the thread that runs each chunk (numba's thread count
    is per thread), see :func:`quasivel.studies.worker_threads.limit_worker_threads`.

    Parameters
    ----------
    threads_by_host : dict of str to int
        Task threads of all workers per host when the sweep started; a host not
        in it counts the worker's own threads.
    """

    name = _PLUGIN

    def __init__(self, threads_by_host: dict[str, int]):
        self.threads_by_host = dict(threads_by_host)

    def setup(self, worker):
        """Compute this worker's cap and store it for its chunks.

        Parameters
        ----------
        worker : distributed.Worker
        """
        import numba

        from .worker_threads import limit_worker_threads

        own = max(1, int(worker.state.nthreads))
        shared = max(own, int(self.threads_by_host.get(get_address_host(worker.address), own)))
        limit_worker_threads(max(1, numba.config.NUMBA_NUM_THREADS // shared))


def cluster_identity(client) -> tuple[str, str]:
    """The ``(code, cpu)`` of the cluster's workers, checked against this process.

    Parameters
    ----------
    client : distributed.Client

    Raises
    ------
    QuasivelError
        No workers, a worker running other code than this process, or workers of different CPUs.
    """
    try:
        client.wait_for_workers(1, timeout=20)
    except TimeoutError:
        raise QuasivelError("the Dask cluster has no workers (waited 20 s)") from None
    found = client.run(sweep_store.process_identity)
    code = sweep_store.code_identity()
    for addr, (c, _) in sorted(found.items()):
        if c != code:
            raise QuasivelError(f"Dask worker {addr} runs other code ({c}) than this process ({code}); install the "
                                "same quasivel, numpy and numba on every worker")
    cpus = sorted({cpu for _, cpu in found.values()})
    if len(cpus) > 1:
        raise QuasivelError(f"the Dask workers have different CPUs ({'; '.join(cpus)}): their runs could differ in "
                            "the last bits; use workers of one CPU type")
    return code, cpus[0]


def _chunk_on_worker(run_chunk, ctx, samples):
    """Run ``run_chunk(ctx, samples)`` on a worker; return the worker's identity with the rows."""
    return distributed.get_worker().address, sweep_store.process_identity(), run_chunk(ctx, samples)


def run_dask(run_chunk, ctx, chunks, client, on_rows, identity: tuple[str, str]):
    """Run ``chunks`` on the cluster, at most two per worker thread (at least four) in flight.

    Parameters
    ----------
    run_chunk : callable
        ``run_chunk(ctx, samples) -> rows``, a module-level function the workers can import
        (the sweep passes its own chunk runner).
    ctx : object
        Sent with every task.
    chunks : iterator of list of int
    client : distributed.Client
    on_rows : callable
        Called in this process with each chunk's rows, as chunks complete.
    identity : tuple of str
        The ``(code, cpu)`` every chunk must come from.

    Raises
    ------
    QuasivelError
        A chunk killed its workers ``distributed.scheduler.allowed-failures`` times (and, where
        other chunks had shared its workers, again when it ran alone), or came from a worker
        with other code or CPU.
    """
    hosts: dict[str, int] = {}
    nthreads = client.nthreads()
    for addr, t in nthreads.items():
        host = get_address_host(addr)
        hosts[host] = hosts.get(host, 0) + t
    client.register_plugin(NumbaThreads(hosts), name=_PLUGIN)
    chunks = iter(chunks)
    futures = distributed.as_completed(loop=client.loop)
    in_flight: dict = {}
    limit = max(4, 2 * sum(nthreads.values()))

    def submit(ch):
        f = client.submit(_chunk_on_worker, run_chunk, ctx, ch, pure=False)
        in_flight[f] = ch
        futures.add(f)

    def accept(result):
        addr, who, rows = result
        if who != identity:
            raise QuasivelError(f"Dask worker {addr} joined with other code or CPU ({who[0]}; {who[1]}) than the "
                                f"sweep's ({identity[0]}; {identity[1]}); finished chunks are saved")
        on_rows(rows)

    try:
        while True:
            for ch in chunks:
                submit(ch)
                if len(in_flight) >= limit:
                    break
            if not in_flight:
                return
            # KilledWorker marks every chunk that was on a worker each time it died: the chunk that kills
            # its workers is always among the marked ones, with any chunk that shared its worker as
            # often. A lone mark names it; of several, each but the last runs again alone on the cluster
            # once the others are done (a chunk that kills its worker then is the one, and is named),
            # and the last, if every other came back, is named without running it again.
            suspects = []
            for fut in futures:
                ch = in_flight.pop(fut)
                try:
                    result = fut.result()
                except distributed.KilledWorker:
                    suspects.append(ch)
                    continue
                fut.release()
                accept(result)
                if not suspects:
                    for nxt in chunks:
                        submit(nxt)
                        break
            while suspects:
                ch = suspects.pop(0)
                if not suspects:
                    raise QuasivelError(f"the chunk of samples {ch[0]}..{ch[-1]} killed its Dask worker again and "
                                        "again (out of memory?); finished chunks are saved")
                fut = client.submit(_chunk_on_worker, run_chunk, ctx, ch, pure=False)
                in_flight[fut] = ch
                try:
                    result = fut.result()
                except distributed.KilledWorker:
                    suspects = [ch]
                    continue
                del in_flight[fut]
                fut.release()
                accept(result)
    finally:
        if in_flight:
            client.cancel(list(in_flight))
