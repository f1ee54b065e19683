"""Dask clients for sweeps and the regression.

Local (no address): a cluster of worker processes, one thread each, on 127.0.0.1. Its comms
are TLS with temporary credentials that only this process and its workers hold, so another
local process or user cannot submit work to it; no HTTP server listens unless the dashboard is
asked for, and the dashboard binds to 127.0.0.1 unless its address names a host.

Remote (an address or a scheduler file): an existing scheduler, with the TLS files the user
gives, and a connect bounded in time that fails with one line naming the address.
"""
from __future__ import annotations

import json
import logging
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

from pipeline import numerics

log = logging.getLogger(__name__)

#: each worker is one process with one thread; numeric libraries must not spawn more
THREAD_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}

#: what the dashboard binds to when it is on and no address is given
DEFAULT_DASHBOARD = "127.0.0.1:8787"

#: beyond the connect timeout, how long the TLS/protocol handshake and the first exchange with
#: the scheduler may take before the attempt is abandoned (distributed bounds the TCP connect
#: but not the handshake read: a peer that accepts and stays silent would block for ever)
HANDSHAKE_GRACE = 3.0


class ClusterError(RuntimeError):
    """The cluster could not be started or reached; the message is one line."""


def current() -> tuple[str, Any]:
    """What Dask this process has: ("worker", None) inside a Dask worker, ("client", the
    client) with a default client, ("none", None) otherwise (without importing distributed
    when nothing has: its import costs half a second)."""
    import sys

    if "distributed" not in sys.modules:
        return "none", None
    from distributed import get_client, get_worker

    try:
        get_worker()
        return "worker", None
    except ValueError:
        pass
    try:
        return "client", get_client()
    except ValueError:
        return "none", None


def dashboard_bind(address: str | None) -> str:
    """Where the dashboard listens: an address without a host (":0", "8787", ":8787") binds
    to 127.0.0.1, not to every interface as distributed would; a host given is kept."""
    if address is None or not str(address).strip():
        return DEFAULT_DASHBOARD
    out = []
    for part in str(address).split(","):
        part = part.strip()
        if part.isdigit():
            part = f"127.0.0.1:{part}"
        elif part.startswith(":"):
            part = f"127.0.0.1{part}"
        out.append(part)
    return ",".join(out)


def __getattr__(name: str) -> Any:
    # The scheduler and worker classes subclass distributed's, which takes a second to import;
    # they are built on first use (Hydra imports this module on every run through the launcher
    # plugin) and kept as module attributes so that pickle finds them in the worker processes.
    if name in ("NoHTTPScheduler", "NoHTTPWorker"):
        _define_servers()
        return globals()[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _define_servers() -> None:
    from distributed import Scheduler, Worker

    # distributed always starts an HTTP server on every scheduler (port 8787) and worker (a
    # random port), dashboard or not: health, Prometheus and JSON routes nobody here reads.
    # Without a dashboard nothing should listen beyond the comms.
    class NoHTTPScheduler(Scheduler):
        """A Scheduler that serves no HTTP."""

        def start_http_server(self, routes, dashboard_address, default_port=0,
                              ssl_options=None):
            return None

    class NoHTTPWorker(Worker):
        """A Worker that serves no HTTP."""

        def start_http_server(self, routes, dashboard_address, default_port=0,
                              ssl_options=None):
            return None

    for cls in (NoHTTPScheduler, NoHTTPWorker):
        cls.__module__ = __name__
        cls.__qualname__ = cls.__name__
        globals()[cls.__name__] = cls


def remote_security(tls_ca_file: str | None = None, tls_client_cert: str | None = None,
                    tls_client_key: str | None = None,
                    require_encryption: bool | None = None) -> Any:
    """distributed's Security for a client of an existing scheduler; what is not given falls
    back to Dask's configuration (``distributed.comm.tls.*``)."""
    from distributed.security import Security

    files = {"tls_ca_file": tls_ca_file, "tls_client_cert": tls_client_cert,
             "tls_client_key": tls_client_key}
    for key, path in files.items():
        if path is not None and not Path(path).is_file():
            raise ClusterError(f"{key}: no such file: {path}")
    kwargs = {k: str(v) for k, v in files.items() if v is not None}
    return Security(require_encryption=require_encryption, **kwargs)


def _reason(exc: BaseException, timeout: float) -> str:
    """One line for why a connection failed."""
    if isinstance(exc, MemoryError):
        # the peer's bytes were read as a frame length
        return "the reply is not Dask's protocol (an HTTP server or another service?)"
    text = str(exc).strip().splitlines()
    first = text[0] if text else type(exc).__name__
    if first.startswith("Timed out trying to connect"):
        cause = exc.__cause__
        if isinstance(cause, ConnectionRefusedError) or "refused" in str(cause or ""):
            return f"connection refused (retried for {timeout:g} s)"
        detail = str(cause).strip().splitlines()[0] if cause and str(cause).strip() else ""
        return f"no connection within {timeout:g} s" + (f" ({detail})" if detail else "")
    return first if first.startswith(type(exc).__name__) else f"{type(exc).__name__}: {first}"


def connect(address: str, timeout: float = 10.0, security: Any = None) -> Any:
    """A Client of the scheduler at ``address``, or ClusterError within about
    ``timeout + HANDSHAKE_GRACE`` seconds."""
    from distributed import Client

    # A daemon thread with a deadline rather than an executor: a handshake that never ends
    # must not keep the interpreter from exiting.
    box: dict[str, Any] = {}
    lock = threading.Lock()

    def attempt() -> None:
        try:
            # not the process's default client: the callers submit through it explicitly,
            # and a Client whose connection failed would otherwise stay registered as the
            # default, where get_client() in the same process (a notebook, a test run)
            # finds it and waits on it for ever
            client = Client(address, timeout=timeout, security=security,
                            set_as_default=False)
        except BaseException as exc:  # reported by the caller's thread
            box["error"] = exc
            return
        with lock:
            if box.get("abandoned"):
                client.close()
            else:
                box["client"] = client

    thread = threading.Thread(target=attempt, name=f"connect {address}", daemon=True)
    quiet = logging.getLogger("distributed")
    level = quiet.level
    # the comm layer logs each failed attempt; the one-line error says it all
    quiet.setLevel(logging.CRITICAL)
    try:
        thread.start()
        thread.join(timeout + HANDSHAKE_GRACE)
    finally:
        quiet.setLevel(level)
    with lock:
        if "client" in box:
            return box["client"]
        if "error" in box:
            raise ClusterError(f"cannot connect to the Dask scheduler at {address}: "
                               f"{_reason(box['error'], timeout)}") from None
        box["abandoned"] = True
    raise ClusterError(f"cannot connect to the Dask scheduler at {address}: no Dask handshake "
                       f"within {timeout + HANDSHAKE_GRACE:g} s (is it a Dask scheduler?)")


def scheduler_address(scheduler_file: str) -> str:
    """The address a scheduler wrote to its ``--scheduler-file``."""
    try:
        address = json.loads(Path(scheduler_file).read_text())["address"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ClusterError(f"scheduler file {scheduler_file}: cannot read the address "
                           f"({type(exc).__name__}: {exc})") from None
    return str(address)


def _local_cluster(n_workers: int, threads_per_worker: int, host: str, dashboard: bool,
                   dashboard_address: str | None, env: dict[str, str]) -> Any:
    import dask
    from distributed import Nanny, Scheduler, SpecCluster
    from distributed.security import Security
    from distributed.worker_memory import parse_memory_limit

    # LocalCluster(security=True) with its scheduler class swapped: LocalCluster fixes the
    # Scheduler class, and the stock one always serves HTTP.
    security = Security.temporary()
    scheduler_cls = Scheduler if dashboard else __getattr__("NoHTTPScheduler")
    scheduler = {"cls": scheduler_cls, "options": {
        "host": host, "port": 0, "protocol": "tls://", "security": security,
        "dashboard": dashboard,
        "dashboard_address": dashboard_bind(dashboard_address) if dashboard else None}}
    worker = {"cls": Nanny, "options": {
        "host": host, "protocol": "tls://", "security": security,
        "nthreads": threads_per_worker, "env": dict(env),
        "memory_limit": parse_memory_limit("auto", 1, n_workers, logger=log),
        "dashboard": False, "dashboard_address": None,
        "worker_class": __getattr__("NoHTTPWorker"), "silence_logs": logging.WARNING}}
    # The pinned numerics (pipeline/numerics.py) go into the nannies' pre-spawn environment:
    # a worker process loads numpy before it applies the nanny's ``env``, so only variables
    # set before the spawn choose its kernels. A nanny takes them from os.environ before its
    # config, so both hold the pins while the nannies are made (and keep them for restarts).
    with numerics.children_pinned() as pinned, dask.config.set(
            {"distributed.nanny.pre-spawn-environ": {
                **dask.config.get("distributed.nanny.pre-spawn-environ", default={}),
                **pinned}}):
        return SpecCluster(scheduler=scheduler, workers={i: worker for i in range(n_workers)},
                           security=security, silence_logs=logging.WARNING)


def _announce_dashboard(client: Any) -> None:
    """The dashboard's address on stdout (not only the log, which a sweep's Hydra logging may
    not show): the user opens it while the sweep runs."""
    import importlib.util

    note = ("" if importlib.util.find_spec("bokeh")
            else " (bokeh is not installed, so the page shows only a notice)")
    print(f"Dask dashboard: {client.dashboard_link}{note}", flush=True)


@contextmanager
def dask_client(address: str | None = None, n_workers: int = 2, threads_per_worker: int = 1,
                host: str = "127.0.0.1", dashboard_address: str | None = None,
                env: dict[str, str] | None = None, *, dashboard: bool = False,
                scheduler_file: str | None = None, connect_timeout: float = 10.0,
                tls_ca_file: str | None = None, tls_client_cert: str | None = None,
                tls_client_key: str | None = None,
                require_encryption: bool | None = None) -> Iterator[Any]:
    """A Client of an existing scheduler (``address`` or ``scheduler_file``) or of a local
    cluster that lives as long as the context. ``dashboard_address`` applies to the local
    cluster, the TLS options and ``connect_timeout`` to an existing scheduler; ``dashboard``
    starts the local cluster's dashboard, and for either prints its address.
    Raises ClusterError (one line) when the scheduler cannot be reached."""
    import distributed  # noqa: F401  (its first import sets its loggers' levels)

    # the scheduler's and nannies' chatter is not the user's business at INFO level
    for name in ("distributed", "bokeh", "tornado"):
        logging.getLogger(name).setLevel(logging.WARNING)
    if scheduler_file and not address:
        address = scheduler_address(scheduler_file)
    if address:
        security = remote_security(tls_ca_file, tls_client_cert, tls_client_key,
                                   require_encryption)
        if (address.startswith("tls://")
                and security.get_connection_args("client").get("ssl_context") is None):
            raise ClusterError(f"cannot connect to the Dask scheduler at {address}: tls:// "
                               "needs tls_ca_file, tls_client_cert and tls_client_key")
        client = connect(address, connect_timeout, security)
        if dashboard:
            _announce_dashboard(client)
        try:
            yield client
        finally:
            client.close()
        return
    cluster = _local_cluster(n_workers, threads_per_worker, host, dashboard,
                             dashboard_address, env or THREAD_ENV)
    try:
        from distributed import Client

        client = Client(cluster)
        if dashboard:
            _announce_dashboard(client)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()
