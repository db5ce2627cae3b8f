"""MAVLink 2 over UDP or TCP: URL parsing and a socket adapter that never crashes a run.

Imports nothing from :mod:`auvsim`. Messages are encoded and decoded by
``pymavlink.dialects.v20.common``; the sockets are plain :mod:`socket` ones so that every
failure mode is explicit (pymavlink's ``mavutil`` swallows UDP errors and retries TCP
connects for seconds).

URL forms (:func:`parse_url`)
-----------------------------
``udpout:HOST:PORT``  send datagrams to HOST:PORT (a ground station listening there, e.g.
                      QGroundControl on 14550); replies from that address are received.
``udpin:HOST:PORT``   bind HOST:PORT and talk to whoever sent the last datagram (nothing is
                      sent before the first one arrives).
``tcp:HOST:PORT``     connect to a TCP server.
``tcpin:HOST:PORT``   listen on HOST:PORT and talk to the first client that connects (PX4
                      SITL's ``simulator_mavlink`` is a TCP client of 127.0.0.1:4560);
                      :meth:`MavlinkLink.accept` waits for it, nothing is sent before.

A peer that cannot be reached (connection refused, ICMP port unreachable, reset) gives one
:class:`MavlinkUnavailableWarning`; sending then carries on silently (UDP) or stops (TCP),
and the caller's run continues.
"""

from __future__ import annotations

import os
import select
import socket
import sys
import time
import warnings
from dataclasses import dataclass

import pymavlink
from pymavlink.dialects.v20 import common as mavlink

SCHEMES = ("udpout", "udpin", "tcp", "tcpin")
ACCEPTED_FORMS = "udpout:HOST:PORT, udpin:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT"
CONNECT_TIMEOUT_S = 2.0
_RECV_BYTES = 65535
#: Source folders whose frames warnings skip, so that they point at the caller's code.
_INTERNAL_PATHS = (os.path.dirname(__file__), os.path.dirname(pymavlink.__file__))


class MavlinkUrlError(ValueError):
    """A MAVLink URL is not one of :data:`ACCEPTED_FORMS`."""


class MavlinkBindError(ValueError):
    """A listening endpoint (``tcpin``) cannot be opened: bad address or port in use."""


class MavlinkUnavailableWarning(RuntimeWarning):
    """The MAVLink peer could not be reached; the run continues without it."""


def caller_stacklevel() -> int:
    """``warnings.warn`` stacklevel of the first frame outside telemetry and pymavlink."""
    frame, level = sys._getframe(1), 1
    while frame is not None and any(
        frame.f_code.co_filename.startswith(path) for path in _INTERNAL_PATHS
    ):
        frame, level = frame.f_back, level + 1
    return level


@dataclass(frozen=True)
class MavlinkUrl:
    """A parsed MAVLink endpoint: ``scheme`` in :data:`SCHEMES`, ``host``, ``port``."""

    scheme: str
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.scheme}:{self.host}:{self.port}"


def parse_url(url: str) -> MavlinkUrl:
    """Parse ``udpout:HOST:PORT``, ``udpin:HOST:PORT``, ``tcp:HOST:PORT``, ``tcpin:HOST:PORT``.

    Raises
    ------
    MavlinkUrlError
        Naming ``url`` and the accepted forms.
    """
    parts = str(url).split(":")
    problem = None
    if len(parts) != 3:
        problem = "expected SCHEME:HOST:PORT"
    elif parts[0] not in SCHEMES:
        problem = f"unknown scheme {parts[0]!r}"
    elif not parts[1]:
        problem = "empty host"
    elif not parts[2].isdigit() or not 0 <= int(parts[2]) < 65536:
        problem = f"port {parts[2]!r} is not an integer in 0..65535"
    elif int(parts[2]) == 0 and parts[0] not in ("udpin", "tcpin"):
        problem = "port 0 (any free port) is only for udpin/tcpin"
    if problem:
        raise MavlinkUrlError(
            f"MAVLink url = {url!r}: {problem}; accepted forms are {ACCEPTED_FORMS}"
        )
    return MavlinkUrl(parts[0], parts[1], int(parts[2]))


class MavlinkLink:
    """A MAVLink 2 endpoint: encode/send messages, receive and decode.

    Parameters
    ----------
    url : str
        See :func:`parse_url`.
    system_id, component_id : int
        Our MAVLink source ids.
    connect_timeout_s : float
        TCP connect timeout [s] (wall clock).

    Attributes
    ----------
    mav : pymavlink.dialects.v20.common.MAVLink
        Encoder/decoder; ``link.mav.<message>_send(...)`` sends through this link.
    available : bool
        False after the peer was found unreachable (TCP: nothing is sent any more).
    """

    def __init__(
        self,
        url: str,
        *,
        system_id: int = 1,
        component_id: int = 1,
        connect_timeout_s: float = CONNECT_TIMEOUT_S,
    ):
        self.url = parse_url(url)
        for name, value in (("system_id", system_id), ("component_id", component_id)):
            if not 0 < int(value) < 256:
                raise MavlinkUrlError(f"{name} = {value!r}: expected an integer in 1..255")
        self.mav = mavlink.MAVLink(self, int(system_id), int(component_id))
        self.mav.robust_parsing = True
        self.available = True
        self.warned = False
        self._peer: tuple[str, int] | None = None
        self._sock: socket.socket | None = None
        self._listener: socket.socket | None = None
        self._timeout_s = connect_timeout_s
        self._open(connect_timeout_s)

    @property
    def local_port(self) -> int | None:
        """The port bound by ``udpin``/``tcpin`` (useful with port 0), else None."""
        sock = self._listener or (self._sock if self.url.scheme == "udpin" else None)
        return None if sock is None else int(sock.getsockname()[1])

    @property
    def connected(self) -> bool:
        """A ``tcpin`` client has connected (always True for the other schemes)."""
        return self.url.scheme != "tcpin" or self._sock is not None

    def accept(self, timeout_s: float) -> bool:
        """``tcpin``: wait up to ``timeout_s`` [s] for the client; True once connected."""
        if self.connected or self._listener is None:
            return self.connected
        if not select.select([self._listener], [], [], max(0.0, timeout_s))[0]:
            return False
        sock, self._peer = self._listener.accept()
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.settimeout(self._timeout_s)
        self._sock = sock
        return True

    # ------------------------------------------------------------------ socket
    def _open(self, timeout_s: float) -> None:
        host, port = self.url.host, self.url.port
        try:
            if self.url.scheme == "tcpin":
                listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
                listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                try:
                    listener.bind((host, port))
                    listener.listen(1)
                except OSError as exc:
                    listener.close()
                    raise MavlinkBindError(
                        f"cannot listen on {self.url}: {exc.strerror or exc} (another simulator "
                        "may hold the port; pick another with tcpin:HOST:PORT)"
                    ) from None
                self._listener = listener
                return
            if self.url.scheme == "tcp":
                sock = socket.create_connection((host, port), timeout=timeout_s)
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            else:
                sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                if self.url.scheme == "udpin":
                    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                    sock.bind((host, port))
                else:  # connected, so that ICMP "port unreachable" is reported to us
                    self._peer = (socket.gethostbyname(host), port)
                    sock.connect(self._peer)
            # TCP: blocking sends bounded by the timeout (a partial packet would corrupt the
            # stream); UDP: non-blocking, a full buffer drops the datagram.
            sock.settimeout(timeout_s if self.url.scheme == "tcp" else 0.0)
            self._sock = sock
        except OSError as exc:
            self._unavailable(f"cannot open {self.url}: {exc}")

    def _unavailable(self, reason: str) -> None:
        if self.url.scheme in ("tcp", "tcpin") or (self._sock is None and self._listener is None):
            self.available = False
        if not self.warned:
            self.warned = True
            warnings.warn(
                f"MAVLink peer {self.url} unavailable ({reason}); the run continues without it",
                MavlinkUnavailableWarning,
                stacklevel=caller_stacklevel(),
            )

    def write(self, buf: bytes) -> None:
        """Send one encoded packet (called by ``self.mav``); errors warn once, never raise."""
        if not self.available or self._sock is None:
            return
        try:
            if self.url.scheme in ("tcp", "tcpin"):
                self._sock.sendall(buf)
            elif self.url.scheme == "udpout":
                self._sock.send(buf)
            elif self._peer is not None:
                self._sock.sendto(buf, self._peer)
        except BlockingIOError:
            pass  # socket buffer full: drop this packet, telemetry is lossy by nature
        except OSError as exc:
            self._unavailable(str(exc))

    def send(self, message) -> None:
        """Send a pymavlink message object."""
        self.mav.send(message)

    # ------------------------------------------------------------------ receive
    def _read_available(self) -> bytes:
        chunks = []
        while self._sock is not None and self.available:
            if not select.select([self._sock], [], [], 0.0)[0]:
                break
            try:
                if self.url.scheme in ("tcp", "tcpin"):
                    data = self._sock.recv(_RECV_BYTES)
                    if not data:
                        self._unavailable("connection closed by peer")
                        break
                else:
                    data, addr = self._sock.recvfrom(_RECV_BYTES)
                    if self.url.scheme == "udpin":
                        self._peer = addr
                chunks.append(data)
            except BlockingIOError:
                break
            except OSError as exc:  # e.g. ECONNREFUSED reported on a UDP socket
                self._unavailable(str(exc))
                break
        return b"".join(chunks)

    def receive(self, timeout_s: float = 0.0) -> list:
        """Messages that arrive within ``timeout_s`` [s, wall clock] (0: only those waiting).

        Returns as soon as at least one message has been decoded, or at the timeout.
        """
        deadline = time.monotonic() + max(0.0, timeout_s)
        messages: list = []
        while True:
            data = self._read_available()
            if data:
                messages.extend(self.mav.parse_buffer(data) or [])
            remaining = deadline - time.monotonic()
            if messages or remaining <= 0 or self._sock is None or not self.available:
                return [m for m in messages if m.get_type() != "BAD_DATA"]
            select.select([self._sock], [], [], remaining)

    # ------------------------------------------------------------------ lifetime
    def close(self) -> None:
        for sock in (self._sock, self._listener):
            if sock is not None:
                sock.close()
        self._sock = self._listener = None
        self.available = False

    def __enter__(self) -> MavlinkLink:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
