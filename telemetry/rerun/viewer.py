"""The ``rerun`` CLI as a subprocess (native viewer, gRPC server, web viewer) and its ports.

Processes are started in their own session and stopped as a group, so nothing outlives
:meth:`ViewerProcess.stop`; their output goes to a temporary file, read only to explain a
failure. Everything binds to ``127.0.0.1`` unless the caller passes another address.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.parse
from collections.abc import Sequence
from pathlib import Path

from telemetry.mavlink.transport import port_open

DEFAULT_GRPC_PORT = 9876
DEFAULT_WEB_PORT = 9090


def find_rerun_executable() -> str | None:
    """Path of the ``rerun`` CLI: on ``PATH``, else beside the running Python."""
    found = shutil.which("rerun")
    if found:
        return found
    beside = Path(sys.executable).parent / "rerun"
    return str(beside) if beside.exists() else None


def grpc_url(host: str, port: int) -> str:
    """rerun's proxy URL for a gRPC server, e.g. ``rerun+http://127.0.0.1:9876/proxy``."""
    return f"rerun+http://{host}:{port}/proxy"


def web_viewer_url(host: str, web_port: int, grpc_port: int) -> str:
    """URL that opens the web viewer on ``host:web_port`` streaming from ``grpc_port``."""
    return f"http://{host}:{web_port}/?url=" + urllib.parse.quote(
        grpc_url(host, grpc_port), safe=""
    )


def parse_grpc_url(url: str) -> tuple[str, int]:
    parsed = urllib.parse.urlparse(url)
    if parsed.scheme not in ("rerun", "rerun+http", "rerun+https", "http", "https"):
        raise ValueError(
            f"connect URL = {url!r}: expected rerun+http://HOST:PORT/proxy (scheme "
            "rerun, rerun+http or rerun+https)"
        )
    if not parsed.hostname:
        raise ValueError(f"connect URL = {url!r}: no host; expected rerun+http://HOST:PORT/proxy")
    default = 443 if parsed.scheme.endswith("https") else DEFAULT_GRPC_PORT
    return parsed.hostname, parsed.port or default


class ViewerProcess:
    """A ``rerun`` CLI subprocess this module started (viewer or server); stop with
    :meth:`stop`, or use as a context manager.

    Its output goes to an anonymous temporary file (read back only to explain a failure),
    so a viewer left running after this process exits never blocks on a full pipe.
    """

    def __init__(self, args: Sequence[str], *, host: str, grpc_port: int, web_port=None):
        self.args = list(args)
        self.host, self.grpc_port, self.web_port = host, grpc_port, web_port
        self._output = tempfile.TemporaryFile()  # noqa: SIM115 - closed in stop()
        self.process = subprocess.Popen(
            self.args, stdout=self._output, stderr=self._output, start_new_session=True
        )

    @property
    def grpc_url(self) -> str:
        return grpc_url(self.host, self.grpc_port)

    @property
    def web_url(self) -> str | None:
        if self.web_port is None:
            return None
        return web_viewer_url(self.host, self.web_port, self.grpc_port)

    def wait_ready(self, timeout_s: float, grace_s: float) -> str | None:
        """Wait for the ports to listen and the process to stay alive ``grace_s`` more.

        Returns ``None`` when ready, else the reason (exit status and last output line,
        or the timeout); on failure the process is stopped.
        """
        ports = [self.grpc_port] + ([self.web_port] if self.web_port is not None else [])
        deadline = time.monotonic() + timeout_s
        while not all(port_open(self.host, p, 0.2) for p in ports):
            if self.process.poll() is not None:
                return self._failure()
            if time.monotonic() > deadline:
                self.stop()
                return f"ports {ports} on {self.host} not listening after {timeout_s} s"
            time.sleep(0.05)
        deadline = time.monotonic() + grace_s
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                return self._failure()
            time.sleep(0.05)
        return None

    def output(self) -> str:
        """Everything the process printed so far (ANSI colour codes removed)."""
        text = os.pread(self._output.fileno(), 1 << 20, 0).decode(errors="replace")
        return re.sub(r"\x1b\[[0-9;]*m", "", text)

    def _failure(self) -> str:
        self.process.wait()
        lines = [ln.strip() for ln in self.output().splitlines() if ln.strip()]
        self.stop()
        last = lines[-1] if lines else "no output"
        return f"`{Path(self.args[0]).name}` exited with status {self.process.returncode}: {last}"

    def alive(self) -> bool:
        return self.process.poll() is None

    def stop(self, timeout_s: float = 5.0) -> None:
        """Stop the process *group*: the ``rerun`` on PATH may be a wrapper whose child
        (the real viewer/server) would otherwise outlive it."""
        self._signal_group(signal.SIGTERM)
        try:
            self.process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self._signal_group(signal.SIGKILL)
            self.process.wait(timeout=timeout_s)
        self._signal_group(signal.SIGKILL)  # any child left in the group
        self._output.close()

    def _signal_group(self, sig: int) -> None:
        try:
            os.killpg(self.process.pid, sig)  # start_new_session: group id = pid
        except ProcessLookupError:
            pass  # the whole group has already exited

    def __enter__(self) -> ViewerProcess:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def serve_recording(
    path: str | Path,
    *,
    bind: str = "127.0.0.1",
    grpc_port: int = DEFAULT_GRPC_PORT,
    web_port: int = DEFAULT_WEB_PORT,
    timeout_s: float = 20.0,
) -> ViewerProcess:
    """Serve an ``.rrd`` file to the rerun web viewer (``rerun PATH --serve-web --bind``).

    Raises
    ------
    FileNotFoundError
        If ``path`` or the ``rerun`` executable does not exist.
    RuntimeError
        If the server does not come up (the reason names the exit status or timeout).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such .rrd file")
    exe = find_rerun_executable()
    if exe is None:
        raise FileNotFoundError("the `rerun` executable is neither on PATH nor beside Python")
    proc = ViewerProcess(
        [exe, str(path), "--serve-web", "--bind", bind, "--port", str(grpc_port),
         "--web-viewer-port", str(web_port)],
        host=bind, grpc_port=grpc_port, web_port=web_port,
    )  # fmt: skip
    reason = proc.wait_ready(timeout_s, grace_s=0.3)
    if reason is not None:
        raise RuntimeError(f"rerun web viewer for {path} did not start: {reason}")
    return proc
