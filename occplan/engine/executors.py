"""Where runs execute: a local process pool or a Dask distributed cluster.

Both executors have one method, `map_unordered(room, configs, run_fn)`, a generator of
`(config, result)` pairs (the run function's typed result) in completion order. Closing the generator early (an exception or
Ctrl-C in the consumer) cancels the runs not yet started. A run's result depends only on its
config, so every executor and worker count gives the same numbers.

- `LocalExecutor(workers)`: `concurrent.futures.ProcessPoolExecutor` (forkserver start method on
  Linux: workers do not inherit the parent's threads), all cores by default; `workers=1` runs in
  this process (no pool, easiest to debug and profile).
- `DaskExecutor(scheduler, workers, security)`: `distributed.Client(scheduler)` for an existing
  cluster, or a `LocalCluster` of `workers` single-threaded processes when no address is given.
  A `tls://` address is used with TLS through `distributed.Security` (see docs/experiments.md).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
from collections.abc import Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from occplan.engine.config import RunConfig
from occplan.engine.execute import RunFunction, execute
from occplan.errors import ParameterError, WorkerError
from occplan.model.room import Room

EXECUTORS = ("local", "dask")


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _ignore_sigint() -> None:
    # Ctrl-C reaches every process of the terminal's group; only the parent handles it (it cancels
    # the pending runs and stops the workers), so a worker never dies half-way through a result.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class LocalExecutor:
    """A process pool on this machine (`workers` processes, default all cores; 1 = in-process)."""

    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        if workers is not None and workers < 1:
            raise ParameterError("workers", f"must be at least 1, got {workers}")
        self.workers = workers or default_workers()
        self._pool: ProcessPoolExecutor | None = None

    def __enter__(self) -> LocalExecutor:
        return self

    def __exit__(self, *_: Any) -> None:
        self.close()

    def start(self) -> None:
        """Start the worker processes now (no-op with one worker): they load the simulation code
        while the caller does other work (a plan places its cameras meanwhile)."""
        if self.workers > 1 and self._pool is None:
            pool = self._get_pool(None)
            for _ in range(self.workers):
                pool.submit(os.getpid)

    def _get_pool(self, run_fn: RunFunction | None) -> ProcessPoolExecutor:
        if self._pool is None:
            method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
            ctx = mp.get_context(method)
            if method == "forkserver":
                # Workers fork from a server that imported the simulation code once.
                modules = ["occplan.engine.execute"]
                if run_fn is not None and getattr(run_fn, "__module__", None):
                    modules.append(run_fn.__module__)
                ctx.set_forkserver_preload(modules)
            self._pool = ProcessPoolExecutor(
                max_workers=self.workers, mp_context=ctx, initializer=_ignore_sigint
            )
        return self._pool

    def map_unordered(
        self, room: Room, configs: Sequence[RunConfig], run_fn: RunFunction | None = None
    ) -> Iterator[tuple[RunConfig, Any]]:
        configs = list(configs)
        if self.workers == 1 or len(configs) <= 1:
            for c in configs:
                yield c, execute(room, c, run_fn)
            return
        pool = self._get_pool(run_fn)
        # Keep at most a few runs queued per worker, so cancelling on Ctrl-C is immediate and a
        # broken pool loses little.
        pending: dict[Future[Any], RunConfig] = {}
        it = iter(configs)
        window = 2 * self.workers
        finished = False
        try:
            while True:
                while len(pending) < window:
                    nxt = next(it, None)
                    if nxt is None:
                        break
                    pending[pool.submit(execute, room, nxt, run_fn)] = nxt
                if not pending:
                    break
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for f in done:
                    c = pending.pop(f)
                    yield c, f.result()
            finished = True
        except BrokenProcessPool:
            raise WorkerError(  # the pool is unusable: `finally` drops it, a later sweep starts anew
                "a worker process died (killed, out of memory, or started from a script without "
                'the `if __name__ == "__main__":` guard that multiprocessing needs; or use '
                "workers=1); finished runs are in the store, the same sweep again computes the rest"
            ) from None
        finally:
            if not finished:
                for f in pending:
                    f.cancel()
                self._terminate()

    def _terminate(self) -> None:
        """Stop the workers now (runs in progress are abandoned; nothing half-written exists)."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        terminate = getattr(pool, "terminate_workers", None)  # Python >= 3.14
        if terminate is not None:
            terminate()
            return
        procs = list(getattr(pool, "_processes", {}).values())
        for p in procs:
            if p.is_alive():
                p.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            p.join(timeout=5)

    def close(self) -> None:
        pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


def tls_security(
    tls_ca_file: str | None = None, tls_cert: str | None = None, tls_key: str | None = None
) -> Any:
    """`distributed.Security` for a `tls://` scheduler: the given files (CA, client certificate,
    client key), else Dask's configuration (`distributed.comm.tls.*`, e.g. the
    DASK_DISTRIBUTED__COMM__TLS__CA_FILE environment variable)."""
    from distributed import Security

    kwargs: dict[str, Any] = {"require_encryption": True}
    if tls_ca_file:
        kwargs["tls_ca_file"] = tls_ca_file
    if tls_cert:
        kwargs["tls_client_cert"] = tls_cert
    if tls_key:
        kwargs["tls_client_key"] = tls_key
    sec = Security(**kwargs)
    if not sec.tls_ca_file:
        raise ParameterError(
            "tls_ca_file",
            "a tls:// scheduler needs a CA file (or the Dask setting distributed.comm.tls.ca-file)",
        )
    for name, path in (
        ("tls_ca_file", sec.tls_ca_file),
        ("tls_cert", sec.tls_client_cert),
        ("tls_key", sec.tls_client_key),
    ):
        if path and not os.path.exists(path):
            raise ParameterError(name, f"TLS file not found: {path}")
    return sec


class DaskExecutor:
    """Runs on a Dask distributed cluster: `scheduler` address, or a LocalCluster when None."""

    name = "dask"

    def __init__(
        self,
        scheduler: str | None = None,
        workers: int | None = None,
        *,
        security: Any = None,
        processes: bool = True,
        client: Any = None,
    ) -> None:
        if workers is not None and workers < 1:
            raise ParameterError("workers", f"must be at least 1, got {workers}")
        self.scheduler = scheduler
        self.workers = workers
        self.security = security
        self.processes = processes
        self._client = client
        self._own_client = client is None
        self._cluster: Any = None

    def __enter__(self) -> DaskExecutor:
        self.client  # noqa: B018  connect now, so a bad address fails before any work
        return self

    def __exit__(self, *_: Any) -> None:
        self.close()

    @property
    def client(self) -> Any:
        if self._client is None:
            self._client = self._connect()
        return self._client

    def _connect(self) -> Any:
        from distributed import Client, LocalCluster

        if self.scheduler:
            addr = self.scheduler
            sec = self.security
            if addr.startswith("tls://") and sec is None:
                sec = tls_security()
            try:
                return Client(addr, security=sec, timeout="20s")
            except (OSError, TimeoutError) as exc:
                raise ParameterError("scheduler", f"cannot reach {addr} ({exc})") from None
            except ValueError as exc:
                raise ParameterError("scheduler", f"{addr}: {exc}") from None
        n = self.workers or default_workers()
        # tcp on loopback even for threads-only clusters (processes=False would default to inproc)
        kwargs: dict[str, Any] = {"protocol": "tcp://"}
        if self.security is not None:
            kwargs.update(security=self.security, protocol="tls://")
        self._cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=self.processes,
            host="127.0.0.1",
            dashboard_address=None,
            **kwargs,
        )
        return Client(self._cluster, security=self.security)

    def map_unordered(
        self, room: Room, configs: Sequence[RunConfig], run_fn: RunFunction | None = None
    ) -> Iterator[tuple[RunConfig, Any]]:
        from distributed import as_completed

        configs = list(configs)
        if not configs:
            return
        client = self.client
        room_f = client.scatter(room, broadcast=True, hash=False)
        futures = {}
        for c in configs:
            f = client.submit(execute, room_f, c, run_fn, key=f"occplan-run-{c.key()}", pure=False)
            futures[f.key] = (f, c)
        finished = False
        try:
            for f in as_completed([f for f, _ in futures.values()]):
                _, c = futures[f.key]
                yield c, f.result()
                f.release()
            finished = True
        finally:
            if not finished:
                client.cancel([f for f, _ in futures.values()], force=True)
            room_f.release()

    def close(self) -> None:
        client, self._client = self._client, None
        if client is not None and self._own_client:
            client.close()
        cluster, self._cluster = self._cluster, None
        if cluster is not None:
            cluster.close()


def make_executor(
    kind: str = "local",
    workers: int | None = None,
    scheduler: str | None = None,
    security: Any = None,
) -> LocalExecutor | DaskExecutor:
    """The executor of `kind` (one of `EXECUTORS`) with `workers` processes, on the Dask
    `scheduler` at that address (dask only; a LocalCluster when None)."""
    if kind == "local":
        if scheduler:
            raise ParameterError("scheduler", "only with the dask executor")
        return LocalExecutor(workers)
    if kind == "dask":
        return DaskExecutor(scheduler, workers, security=security)
    raise ParameterError("executor", f"{kind!r} is not one of {', '.join(EXECUTORS)}")
