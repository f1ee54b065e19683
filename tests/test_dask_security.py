"""The Dask clusters' exposure: TLS on the local cluster, no HTTP server unless the dashboard
is on, the dashboard on 127.0.0.1, and bounded one-line failures for an existing scheduler
that cannot be reached."""
from __future__ import annotations

import http.server
import json
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path
from typing import Any, Callable

import psutil
import pytest

from pipeline.cluster import HANDSHAKE_GRACE, ClusterError, dashboard_bind, dask_client
from tests.conftest import REPO, env_with, pipeline_args


def _bounded(fn: Callable[[], Any], seconds: float) -> dict[str, Any]:
    """{"ok": value} or {"error": exc}, or {"hung": True} if ``fn`` is still running after
    ``seconds`` (it runs in a daemon thread so a hang cannot block the test run)."""
    box: dict[str, Any] = {}

    def run() -> None:
        try:
            box["ok"] = fn()
        except BaseException as exc:
            box["error"] = exc

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(seconds)
    return box or {"hung": True}


def _listening() -> set[tuple[str, int]]:
    """(ip, port) of every socket listening in this process and its children."""
    me = psutil.Process()
    out = set()
    for proc in [me] + me.children(recursive=True):
        try:
            out |= {(c.laddr.ip, c.laddr.port) for c in proc.net_connections(kind="inet")
                    if c.status == psutil.CONN_LISTEN}
        except psutil.NoSuchProcess:
            pass
    return out


def _port(address: str) -> int:
    return int(address.rsplit(":", 1)[1])


def _comm_ports(client: Any) -> set[int]:
    info = client.scheduler_info()
    ports = {_port(info["address"])}
    for addr, worker in info["workers"].items():
        ports |= {_port(addr), _port(worker["nanny"])}
    return ports


@pytest.mark.parametrize("given, bound", [
    (None, "127.0.0.1:8787"), ("", "127.0.0.1:8787"), (":0", "127.0.0.1:0"),
    ("8787", "127.0.0.1:8787"), (":8787", "127.0.0.1:8787"),
    (":0,:8788", "127.0.0.1:0,127.0.0.1:8788"),
    ("0.0.0.0:8787", "0.0.0.0:8787"), ("localhost:0", "localhost:0"),
])
def test_dashboard_without_a_host_binds_to_localhost(given, bound):
    assert dashboard_bind(given) == bound


@pytest.mark.slow
def test_local_cluster_without_dashboard_serves_no_http():
    before = _listening()
    with dask_client(n_workers=2) as client:
        # and the scheduler's INFO chatter stays out of the sweep's log
        assert logging.getLogger("distributed").getEffectiveLevel() >= logging.WARNING
        comms = _comm_ports(client)
        listening = _listening() - before
        info = client.scheduler_info()
        assert info["services"] == {}
        assert all(w["services"] == {} for w in info["workers"].values())
    # the scheduler, two workers and their nannies, nothing else: no HTTP server on 8787
    # (distributed's default even without a dashboard) nor on the workers' random ports
    assert len(comms) == 5
    assert {port for _, port in listening} == comms
    assert {ip for ip, _ in listening} == {"127.0.0.1"}


@pytest.mark.slow
def test_dashboard_on_listens_on_localhost_and_is_printed(capsys):
    before = _listening()
    with dask_client(n_workers=1, dashboard=True, dashboard_address=":0") as client:
        comms = _comm_ports(client)
        listening = _listening() - before
        port = client.scheduler_info()["services"]["dashboard"]
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/health", timeout=10) as resp:
            assert resp.read() == b"ok"
        # bokeh serves the status page itself, not distributed's "install bokeh" notice
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/status", timeout=30) as resp:
            assert b"bokeh" in resp.read().lower()
    assert {p for _, p in listening} == comms | {port}
    assert {ip for ip, _ in listening} == {"127.0.0.1"}  # not 0.0.0.0
    assert f"Dask dashboard: http://127.0.0.1:{port}/status" in capsys.readouterr().out


#: what another local process might try against the sweep's scheduler; prints "ok" and what
#: it ran if it got in
INTRUDER = """
import asyncio, os, ssl, sys
mode, address = sys.argv[1], sys.argv[2]
if mode == "tls-no-cert":
    from distributed.comm import connect

    async def main():
        ctx = ssl.create_default_context()
        ctx.check_hostname = False
        ctx.verify_mode = ssl.CERT_NONE
        comm = await connect(address, timeout=3, ssl_context=ctx)
        await comm.write({"op": "identity"})
        return await asyncio.wait_for(comm.read(), 3)

    print("ok", asyncio.run(main()))
else:
    from distributed import Client
    from distributed.security import Security

    kwargs = {"security": Security.temporary()} if mode == "other-credentials" else {}
    if mode == "plain-tcp":
        address = address.replace("tls://", "tcp://")
    with Client(address, timeout=3, **kwargs) as other:
        print("ok", other.submit(os.getpid).result(timeout=5))  # code run as the user
"""


def _intrude(mode: str, address: str, seconds: float = 30) -> str:
    """Another process's attempt (its own interpreter, as a real intruder would be)."""
    try:
        res = subprocess.run([sys.executable, "-c", INTRUDER, mode, address], cwd=REPO,
                             env=env_with(), capture_output=True, text=True, timeout=seconds)
    except subprocess.TimeoutExpired:
        return "hung"
    return res.stdout


@pytest.mark.slow
def test_local_cluster_refuses_clients_without_its_credentials():
    with dask_client(n_workers=2) as client:
        address = client.scheduler.address
        assert address.startswith("tls://127.0.0.1:")
        # the sweep's own client runs tasks on one-thread workers with THREAD_ENV
        workers = client.scheduler_info()["workers"].values()
        assert [w["nthreads"] for w in workers] == [1, 1]
        assert client.submit(os.environ.get, "OMP_NUM_THREADS", pure=False).result() == "1"
        for mode in ("plain", "plain-tcp", "other-credentials", "tls-no-cert"):
            out = _intrude(mode, address)
            assert not out.startswith("ok"), f"{mode} got in: {out}"
        assert client.submit(sum, [1, 2], pure=False).result() == 3  # still serving its own


class _SilentServer:
    """Accepts connections and never answers."""

    def __init__(self) -> None:
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.conns: list[socket.socket] = []
        self.thread = threading.Thread(target=self._accept, daemon=True)
        self.thread.start()

    def _accept(self) -> None:
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(conn)

    def close(self) -> None:
        for conn in self.conns:
            conn.close()
        self.sock.close()


class _QuietHandler(http.server.BaseHTTPRequestHandler):
    def log_message(self, format: str, *args: Any) -> None:
        pass


class _HTTPServer:
    """Answers every request, Dask's handshake included, with an HTTP error."""

    def __init__(self) -> None:
        self.server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _QuietHandler)
        self.port = self.server.server_address[1]
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()


class _ClosedPort:
    def __init__(self) -> None:
        sock = socket.create_server(("127.0.0.1", 0))
        self.port = sock.getsockname()[1]
        sock.close()

    def close(self) -> None:
        pass


PEERS = {"silent listener": _SilentServer, "closed port": _ClosedPort, "HTTP server": _HTTPServer}


@pytest.mark.parametrize("peer", list(PEERS))
def test_unreachable_scheduler_is_one_line_in_bounded_time(peer):
    server = PEERS[peer]()
    address = f"tcp://127.0.0.1:{server.port}"
    timeout = 1.0

    def enter() -> None:
        with dask_client(address, connect_timeout=timeout):
            pass

    try:
        t0 = time.monotonic()
        result = _bounded(enter, timeout + HANDSHAKE_GRACE + 10)
        elapsed = time.monotonic() - t0
    finally:
        server.close()
    assert "hung" not in result, f"{peer}: still connecting after {elapsed:.0f} s"
    exc = result.get("error")
    assert isinstance(exc, ClusterError), repr(exc)
    msg = str(exc)
    assert "\n" not in msg and address in msg, msg
    assert elapsed < timeout + HANDSHAKE_GRACE + 3, f"{peer}: {elapsed:.1f} s"


def test_tls_address_without_certificates_is_one_line():
    with pytest.raises(ClusterError, match=r"tls://127\.0\.0\.1:1: tls:// needs tls_ca_file"):
        with dask_client("tls://127.0.0.1:1", connect_timeout=1):
            pass
    with pytest.raises(ClusterError, match="tls_ca_file: no such file"):
        with dask_client("tls://127.0.0.1:1", tls_ca_file="/nonexistent/ca.pem"):
            pass


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


@pytest.mark.slow
def test_tls_scheduler_with_certificate_files_and_scheduler_file(tmp_path):
    from distributed.security import Security

    creds = Security.temporary()  # PEM texts: one self-signed CA, cert and key for all
    ca, cert, key = tmp_path / "ca.pem", tmp_path / "cert.pem", tmp_path / "key.pem"
    ca.write_text(creds.tls_ca_file)
    cert.write_text(creds.tls_client_cert)
    key.write_text(creds.tls_client_key)
    for path in (ca, cert, key):
        path.chmod(0o600)
    sched_file = tmp_path / "scheduler.json"
    sched = subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_scheduler", "--protocol", "tls",
         "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--tls-ca-file", str(ca),
         "--tls-cert", str(cert), "--tls-key", str(key), "--scheduler-file", str(sched_file)],
        cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 30
        while not sched_file.exists():
            assert time.monotonic() < deadline and sched.poll() is None, "no scheduler"
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tls://127.0.0.1:")
        with dask_client(scheduler_file=str(sched_file), tls_ca_file=str(ca),
                         tls_client_cert=str(cert), tls_client_key=str(key),
                         connect_timeout=5) as client:
            assert client.scheduler_info()["address"] == address
        with pytest.raises(ClusterError, match="needs tls_ca_file"):
            with dask_client(address, connect_timeout=1):
                pass
    finally:
        _stop(sched)


@pytest.mark.slow
def test_cli_sweep_on_a_silent_scheduler_exits_1_with_one_line(tmp_path):
    server = _SilentServer()
    address = f"tcp://127.0.0.1:{server.port}"
    args = pipeline_args(tmp_path / "out", "hydra/launcher=dask", "stage.b=1.0,2.0",
                         f"hydra.launcher.address={address}",
                         "hydra.launcher.connect_timeout=2", flags=("-m",))
    try:
        t0 = time.monotonic()
        res = subprocess.run(args, cwd=REPO, env=env_with(), capture_output=True, text=True,
                             timeout=50)
        elapsed = time.monotonic() - t0
    finally:
        server.close()
    assert res.returncode == 1, res.stdout[-2000:] + res.stderr[-2000:]
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and address in lines[0], res.stderr
    assert "Traceback" not in res.stdout + res.stderr
    assert elapsed < 2 + HANDSHAKE_GRACE + 20, f"{elapsed:.1f} s"
    assert not (tmp_path / "out" / "runs").exists()


@pytest.mark.parametrize("peer", ["silent listener", "HTTP server"])
def test_a_failed_connect_leaves_no_default_client(peer):
    """A Client whose handshake was abandoned must not stay the process's default: a stage
    that asks get_client() for one (synthesis spreads its starts over it) would wait for
    ever."""
    from distributed import get_client

    server = PEERS[peer]()
    try:
        with pytest.raises(ClusterError):
            with dask_client(f"tcp://127.0.0.1:{server.port}", connect_timeout=1):
                pass
        time.sleep(0.5)  # the abandoned attempt goes on in its thread a little longer
        with pytest.raises(ValueError):
            get_client()
    finally:
        server.close()
