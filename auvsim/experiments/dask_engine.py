"""The Dask engine of the campaigns: an embedded cluster on loopback or an existing one."""

from __future__ import annotations

import logging
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

from auvsim.errors import ConfigError


@contextmanager
def dask_client(workers: int, address: str | None, timeout_s: float) -> Iterator:
    """A ``distributed.Client`` of an embedded ``LocalCluster`` (``workers`` processes of one
    thread, on 127.0.0.1, its dashboard on an ephemeral loopback port) or of the scheduler at
    ``address``; closed on exit.

    The embedded workers are started with Ctrl-C ignored (a terminal sends it to the whole
    process group): the caller gets the ``KeyboardInterrupt`` and closes the cluster, whose
    log lines about the tasks it cancels are then left out.

    Raises
    ------
    auvsim.errors.ConfigError
        Dask distributed is not installed, or no scheduler answered at ``address`` within
        ``timeout_s`` [s].
    """
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:
        raise ConfigError(
            "campaign engine 'dask' needs Dask distributed: pip install -e '.[distributed]'"
        ) from exc
    cluster = None
    try:
        if address is None:
            with sigint_ignored():  # inherited by the worker processes started here
                cluster = LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True,
                    # None does not disable it (distributed 2026.11): an ephemeral loopback
                    # port, so that no cluster warns about another's 8787
                    host="127.0.0.1", dashboard_address="127.0.0.1:0",
                )  # fmt: skip
            client = Client(cluster)
            client.run(_quiet_worker_log)  # the embedded workers are ours: errors only
        else:
            client = Client(address, timeout=f"{timeout_s}s")
    except ValueError as exc:  # distributed's parse of a malformed address
        if address is None:
            raise
        raise ConfigError(
            f"campaign address = {address!r}: not a Dask scheduler address ({exc}); expected "
            "e.g. tcp://HOST:8786"
        ) from None
    except (OSError, TimeoutError) as exc:
        if cluster is not None:
            cluster.close()
        raise ConfigError(
            f"campaign address = {address!r}: no Dask scheduler answered ({exc}); start one "
            "with `dask scheduler` and workers with `dask worker ADDRESS`"
        ) from exc
    try:
        yield client
    except KeyboardInterrupt:
        logging.getLogger("distributed").setLevel(logging.CRITICAL)  # closing busy workers
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _quiet_worker_log() -> None:
    """On an embedded worker: log errors only (not the cancellations of a Ctrl-C)."""
    logging.getLogger("distributed.worker").setLevel(logging.ERROR)


@contextmanager
def sigint_ignored() -> Iterator[None]:
    """SIGINT ignored for the block (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
