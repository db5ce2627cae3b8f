"""The Dask engine of the campaigns: an embedded cluster on loopback or an existing one."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from auvsim.errors import ConfigError


@contextmanager
def dask_client(workers: int, address: str | None, timeout_s: float) -> Iterator:
    """A ``distributed.Client`` of an embedded ``LocalCluster`` (``workers`` processes of one
    thread, on 127.0.0.1, no dashboard) or of the scheduler at ``address``; closed on exit.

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
            cluster = LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True,
                host="127.0.0.1", dashboard_address=None,
            )  # fmt: skip
            client = Client(cluster)
        else:
            client = Client(address, timeout=f"{timeout_s}s")
    except (OSError, TimeoutError) as exc:
        if cluster is not None:
            cluster.close()
        raise ConfigError(
            f"campaign address = {address!r}: no Dask scheduler answered ({exc}); start one "
            "with `dask scheduler` and workers with `dask worker ADDRESS`"
        ) from exc
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
