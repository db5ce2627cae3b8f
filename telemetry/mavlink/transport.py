"""MAVLink 2 over UDP or TCP: the one socket layer of :mod:`telemetry` (issue 16).

Imports nothing from :mod:`auvsim`. :class:`Transport` owns the sockets of one endpoint --
UDP or TCP, client or server, one peer or many -- and moves bytes; :class:`MavlinkLink` is
a single-peer MAVLink 2 link on top of it (the ``run --mavlink`` stream, the PX4 HIL
bridge), and :class:`telemetry.gcs.vehicle_endpoint.VehicleEndpoint` a many-peer one
(every ground station heard from). Messages are encoded and decoded by
``pymavlink.dialects.v20.common``; the sockets are plain :mod:`socket` ones so that every
failure mode is explicit (pymavlink's ``mavutil`` swallows UDP errors and retries TCP
connects for seconds). Listeners on 127.0.0.1 by default (:data:`DEFAULT_GCS_URL`,
:data:`DEFAULT_PX4_SIMULATOR_URL`). :func:`free_port` and :func:`port_open` also serve
the rerun viewer (:mod:`telemetry.rerun.viewer` probes its gRPC and web ports), so that
no other module of :mod:`telemetry` holds socket code; the ArduPilot JSON backend, which
is not MAVLink, keeps its own UDP socket in :mod:`telemetry.autopilots.ardupilot_json`.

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

import select
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from telemetry.mavlink.fast_frames import FramePacker, reset_parser, split_frames
from telemetry.mavlink.impairment import bounded_wait
from telemetry.step_profile import StepProfile
from telemetry.warn_once import WarnOnce

#: Where a ground station listens: QGroundControl's default UDP port on this machine. The
#: default of the ``run --mavlink`` stream and of the ground-station vehicle endpoint.
DEFAULT_GCS_URL = "udpout:127.0.0.1:14550"
#: Where PX4 SITL's ``simulator_mavlink`` connects (a TCP client of 127.0.0.1:4560): the
#: default of the PX4 HIL bridge.
DEFAULT_PX4_SIMULATOR_URL = "tcpin:127.0.0.1:4560"

SCHEMES = ("udpout", "udpin", "tcp", "tcpin")
CONNECT_TIMEOUT_S = 2.0
_RECV_BYTES = 65535
#: Reads per socket and call of :meth:`Transport.receive`: a flood cannot stall a loop.
MAX_READS = 500


class MavlinkUrlError(ValueError):
    """A MAVLink URL is not one of the accepted forms; ``problem`` says what is wrong."""

    def __init__(self, message: str, problem: str = ""):
        super().__init__(message)
        self.problem = problem


class MavlinkBindError(ValueError):
    """A listening endpoint (``tcpin``) cannot be opened: bad address or port in use."""


class MavlinkUnavailableWarning(RuntimeWarning):
    """The MAVLink peer could not be reached; the run continues without it."""


@dataclass(frozen=True)
class MavlinkUrl:
    """A parsed MAVLink endpoint: ``scheme`` in :data:`SCHEMES`, ``host``, ``port``."""

    scheme: str
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.scheme}:{self.host}:{self.port}"


def parse_url(url: str, schemes: tuple[str, ...] = SCHEMES) -> MavlinkUrl:
    """Parse ``SCHEME:HOST:PORT`` with ``SCHEME`` one of ``schemes`` (default: ``udpout``,
    ``udpin``, ``tcp``, ``tcpin``); port 0 (any free port) only for ``udpin`` and ``tcpin``.
    The one URL parser of the project (the CLI's endpoint options use it too).

    Raises
    ------
    MavlinkUrlError
        Naming ``url`` and the accepted forms; ``.problem`` says what is wrong alone.
    """
    scheme, _, rest = str(url).partition(":")
    host, _, port_text = rest.rpartition(":")
    problem = None
    if scheme not in schemes or not host or not port_text:
        problem = "expected SCHEME:HOST:PORT"
    elif not port_text.lstrip("-").isdigit():
        problem = f"port {port_text!r}: expected an integer 1..65535"
    else:
        port, listening = int(port_text), scheme in ("udpin", "tcpin")
        if port == 0 and not listening:
            problem = "port 0 (any free port) is only for a listening udpin/tcpin"
        elif not 0 <= port <= 65535:
            problem = f"port {port}: expected 1..65535" + (
                " (or 0: any free port)" if listening else ""
            )
    if problem:
        forms = ", ".join(f"{name}:HOST:PORT" for name in schemes)
        raise MavlinkUrlError(
            f"MAVLink url = {url!r}: {problem}; accepted forms are {forms}", problem
        )
    return MavlinkUrl(scheme, host, int(port_text))


def free_port(host: str = "127.0.0.1", kind: int = socket.SOCK_STREAM) -> int:
    """A port of ``host`` that was free a moment ago (bind to port 0, read it, close), for
    ``kind`` ``socket.SOCK_STREAM`` (TCP) or ``socket.SOCK_DGRAM`` (UDP); for tests and the
    rerun viewer's ``port=0``."""
    with socket.socket(socket.AF_INET, kind) as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])


def port_open(host: str, port: int, timeout_s: float = 0.5) -> bool:
    """True if a TCP server accepts connections on ``host:port`` within ``timeout_s`` [s]."""
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return True
    except OSError:
        return False


#: The address of a peer: ``(ip, port)`` for UDP, ``("tcp", ip, port)`` for a TCP connection.
Address = tuple


class Transport:
    """The sockets of one MAVLink endpoint; moves bytes, never decodes.

    Parameters
    ----------
    url : MavlinkUrl
        See :func:`parse_url`.
    many_peers : bool
        False (a link): ``udpout`` is a connected UDP socket (ICMP "port unreachable" is
        reported), ``tcpin`` accepts one client. True (the vehicle endpoint):
        ``udpout`` binds an ephemeral port (loopback for a loopback target) and also
        answers anyone who writes to it, ``tcpin`` accepts any number of clients.
    connect_timeout_s : float
        TCP connect timeout [s, wall clock] (``tcp``).
    send_timeout_s : float
        Blocking TCP sends are bounded by this [s] (a partial frame would corrupt the
        stream); UDP sockets never block (a full buffer drops the datagram).
    on_error : callable, optional
        ``on_error(address, reason)``: a TCP connection was closed or failed (it has been
        dropped; ``address`` is its key) or a UDP socket reported an error (``address``
        None, e.g. ECONNREFUSED). Default: ignore.
    impairment : telemetry.mavlink.impairment.LinkImpairment, optional
        Latency, jitter, loss, duplication and reordering of what this endpoint sends
        (``outgoing``: datagrams, or frames written to TCP) and receives (``incoming``:
        datagrams; a TCP stream takes latency and jitter only), seeded. Delayed units
        leave or arrive at the next :meth:`send`, :meth:`receive` or :meth:`flush` on or
        after their time (:meth:`wait` wakes for them); :attr:`impairment_counts`.
    clock : callable
        Wall clock of the impairment [s].

    Raises
    ------
    MavlinkBindError
        ``udpin``/``tcpin`` cannot bind (bad address, port in use).
    OSError
        ``tcp`` cannot connect, or the host does not resolve.
    """

    def __init__(
        self,
        url: MavlinkUrl,
        *,
        many_peers: bool = False,
        connect_timeout_s: float = CONNECT_TIMEOUT_S,
        send_timeout_s: float = CONNECT_TIMEOUT_S,
        on_error: Callable[[Address | None, str], None] | None = None,
        impairment=None,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.url = url
        self.many_peers = bool(many_peers)
        self.stream = url.scheme in ("tcp", "tcpin")
        self.send_timeout_s = float(send_timeout_s)
        self.on_error = on_error or (lambda address, reason: None)
        #: udpout: where datagrams go; udpin (one peer): the last sender.
        self.target: Address | None = None
        #: TCP connections by address.
        self.connections: dict[Address, socket.socket] = {}
        self.listener: socket.socket | None = None
        self.sock: socket.socket | None = None  # the UDP socket
        self._out = self._in = None  # impaired queues (None: that direction as it is)
        if impairment is not None and impairment.active:
            self._out, self._in = impairment.queues(clock, stream_in=self.stream)
        host, port = url.host, url.port
        if url.scheme in ("udpin", "tcpin"):
            self._listen(host, port)
        elif url.scheme == "tcp":
            conn = socket.create_connection((host, port), timeout=connect_timeout_s)
            self._add_connection(conn, ("tcp", host, port))
        else:  # udpout
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                self.target = (socket.gethostbyname(host), port)
                if self.many_peers:  # replies come back to this ephemeral port
                    sock.bind(("127.0.0.1" if self.target[0].startswith("127.") else "", 0))
                else:
                    sock.connect(self.target)
            except OSError:
                sock.close()
                raise
            sock.setblocking(False)
            self.sock = sock

    def _listen(self, host: str, port: int) -> None:
        kind = socket.SOCK_STREAM if self.stream else socket.SOCK_DGRAM
        sock = socket.socket(socket.AF_INET, kind)
        if self.stream:  # a TCP port in TIME_WAIT may be bound again; a UDP port held by
            # another process may not (SO_REUSEADDR would share it, silently: each datagram
            # goes to one of the two)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((host, port))
            if self.stream:
                sock.listen(8 if self.many_peers else 1)
        except OSError as exc:
            sock.close()
            raise MavlinkBindError(
                f"cannot listen on {self.url}: {exc.strerror or exc} (another program "
                f"may hold the port; pick another with {self.url.scheme}:HOST:PORT)"
            ) from None
        sock.setblocking(False)
        if self.stream:
            self.listener = sock
        else:
            self.sock = sock

    def _add_connection(self, conn: socket.socket, address: Address) -> None:
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        # Non-blocking: a read is one system call (no poll first, as a socket with a
        # timeout does), and a send waits for room itself (:meth:`_send_all`).
        conn.setblocking(False)
        self.connections[address] = conn

    @property
    def local_port(self) -> int | None:
        """The local port of the listening or UDP socket (the one chosen for port 0)."""
        sock = self.listener or self.sock
        return None if sock is None else int(sock.getsockname()[1])

    # ------------------------------------------------------------------ connections
    def accept(self, timeout_s: float = 0.0) -> list[Address]:
        """``tcpin``: accept the clients waiting (the first within ``timeout_s`` [s]);
        returns the addresses of the new connections (one client at most for a link)."""
        new: list[Address] = []
        if self.listener is None:
            return new
        wait = max(0.0, timeout_s)
        while self.many_peers or not self.connections:
            if not select.select([self.listener], [], [], wait)[0]:
                break
            wait = 0.0
            try:
                conn, peer = self.listener.accept()
            except OSError:
                break
            address = ("tcp", *peer)
            self._add_connection(conn, address)
            new.append(address)
        return new

    def drop(self, address: Address) -> None:
        """Close and forget one TCP connection (no-op for anything else)."""
        conn = self.connections.pop(address, None)
        if conn is not None:
            conn.close()

    # ------------------------------------------------------------------ impairment
    @property
    def impairment_counts(self) -> dict:
        """What the impairment did to each direction (empty without one)."""
        return {name: dict(q.counts) for name, q in (("out", self._out), ("in", self._in))
                if q is not None}  # fmt: skip

    def flush(self) -> None:
        """Send the delayed outgoing units that are due (no-op without impairment)."""
        if self._out is not None:
            for data, address in self._out.due():
                self._send_now(data, address)

    # ------------------------------------------------------------------ bytes
    def send(self, data: bytes, address: Address | None = None) -> None:
        """Send ``data`` to ``address`` or, with None, to the default peer (``udpout``: the
        target, ``udpin``: the last sender, TCP: the connection); nothing if there is none.
        With an outgoing impairment it leaves when it is due (:meth:`flush`).

        Errors never raise: a TCP connection that fails is dropped and reported, a UDP
        error is reported (:attr:`on_error`), a full UDP buffer drops the datagram.
        """
        if self._out is not None:
            if address is None:  # the peer of now, not of when it leaves
                address = self.target if not self.stream else next(iter(self.connections), None)
            self._out.push((data, address))
            self.flush()
            return
        self._send_now(data, address)

    def _send_now(self, data: bytes, address: Address | None) -> None:
        if address is None:
            address = self.target if not self.stream else next(iter(self.connections), None)
            if address is None:
                return
        if self.stream:
            conn = self.connections.get(address)
            if conn is None:
                return
            try:
                self._send_all(conn, data)
            except OSError as exc:
                self.drop(address)  # gone or stuck: a partial frame would corrupt it
                self.on_error(address, str(exc))
            return
        if self.sock is None:
            return
        try:
            if not self.many_peers and self.url.scheme == "udpout":
                self.sock.send(data)  # connected: ICMP errors come back to us
            else:
                self.sock.sendto(data, address)
        except BlockingIOError:
            pass  # socket buffer full: drop this datagram, telemetry is lossy by nature
        except OSError as exc:
            self.on_error(None, str(exc))

    def _send_all(self, conn: socket.socket, data: bytes) -> None:
        """All of ``data`` on a TCP connection, waiting for room at most ``send_timeout_s``
        [s] in all (``TimeoutError`` after that)."""
        view, deadline = memoryview(data), None
        while view:
            try:
                view = view[conn.send(view) :]
            except BlockingIOError:
                pass
            if view:
                if deadline is None:
                    deadline = time.monotonic() + self.send_timeout_s
                remaining = deadline - time.monotonic()
                if remaining <= 0 or not select.select([], [conn], [], remaining)[1]:
                    raise TimeoutError(f"send blocked for {self.send_timeout_s:g} s")

    def receive(self, max_reads: int = MAX_READS) -> list[tuple[Address, bytes]]:
        """``(address, data)`` of what is waiting, without blocking: one entry per UDP
        datagram (whole frames) or per TCP read (a byte stream: frames may span reads).

        At most ``max_reads`` reads per socket. A TCP connection closed by its peer is
        dropped and reported (:attr:`on_error`). With an incoming impairment: what is due
        of what arrived (and the outgoing units due are sent first).
        """
        self.flush()
        if self._in is None:
            return self._read(max_reads)
        for unit in self._read(max_reads):
            self._in.push(unit)
        return self._in.due()

    def _read(self, max_reads: int) -> list[tuple[Address, bytes]]:
        out: list[tuple[Address, bytes]] = []
        if self.sock is not None:
            for _ in range(max_reads):
                try:
                    data, sender = self.sock.recvfrom(_RECV_BYTES)
                except BlockingIOError:
                    break
                except OSError as exc:  # e.g. ECONNREFUSED reported on a UDP socket
                    self.on_error(None, str(exc))
                    break
                if self.url.scheme == "udpin" and not self.many_peers:
                    self.target = sender
                out.append((sender, data))
        for address, conn in list(self.connections.items()):
            for _ in range(max_reads):
                try:
                    data = conn.recv(_RECV_BYTES)
                    reason = "connection closed by peer"
                except BlockingIOError:
                    break
                except OSError as exc:
                    data, reason = b"", str(exc)
                if not data:
                    self.drop(address)
                    self.on_error(address, reason)
                    break
                out.append((address, data))
                if len(data) < _RECV_BYTES:
                    break  # a stream read returns what is there: nothing is left now
        return out

    def wait(self, timeout_s: float) -> None:
        """Block up to ``timeout_s`` [s] until a socket is readable (or nothing to wait on),
        or a delayed unit of the impairment is due."""
        timeout_s = bounded_wait(timeout_s, self._out, self._in)
        sockets = [s for s in (self.sock, *self.connections.values()) if s is not None]
        if sockets:
            select.select(sockets, [], [], max(0.0, timeout_s))
        elif timeout_s > 0 and (self._out or self._in):
            time.sleep(timeout_s)

    def close(self) -> None:
        for address in list(self.connections):
            self.drop(address)
        for sock in (self.sock, self.listener):
            if sock is not None:
                sock.close()
        self.sock = self.listener = None


class MavlinkLink:
    """A MAVLink 2 endpoint with one peer: encode/send messages, receive and decode.

    Parameters
    ----------
    url : str
        See :func:`parse_url`.
    system_id, component_id : int
        Our MAVLink source ids.
    connect_timeout_s : float
        TCP connect timeout [s] (wall clock); also bounds TCP sends.
    impairment : telemetry.mavlink.impairment.LinkImpairment, optional
        The link's impairment (:class:`Transport`).

    Attributes
    ----------
    mav : pymavlink.dialects.v20.common.MAVLink
        Encoder/decoder; ``link.mav.<message>_send(...)`` sends through this link.
    available : bool
        False after the peer was found unreachable (TCP: nothing is sent any more).
    profile : telemetry.step_profile.StepProfile
        Laps ``encode`` (whatever preceded a send), ``send``, ``receive``, ``decode`` and
        ``wait`` (the lockstep profile of a bridge on this link).
    bad_frames, unknown_frames : int
        Frames dropped by :meth:`receive`: garbage, CRC errors and truncated frames
        (pymavlink's BAD_DATA), and frames of message ids the common dialect does not know
        (``UNKNOWN_<id>``: on a byte stream, what a truncated frame and the bytes after it
        can decode as).
    """

    def __init__(
        self,
        url: str,
        *,
        system_id: int = 1,
        component_id: int = 1,
        connect_timeout_s: float = CONNECT_TIMEOUT_S,
        impairment=None,
    ):
        self.url = parse_url(url)
        for name, value in (("system_id", system_id), ("component_id", component_id)):
            if not 0 < int(value) < 256:
                raise MavlinkUrlError(f"{name} = {value!r}: expected an integer in 1..255")
        self.mav = mavlink.MAVLink(self, int(system_id), int(component_id))
        self.mav.robust_parsing = True
        self.available = True
        self.bad_frames = self.unknown_frames = 0
        self.profile = StepProfile()
        self._warn = WarnOnce()
        self.transport: Transport | None = None
        try:
            self.transport = Transport(
                self.url,
                connect_timeout_s=connect_timeout_s,
                send_timeout_s=connect_timeout_s,
                on_error=lambda address, reason: self._unavailable(reason),
                impairment=impairment,
            )
        except MavlinkBindError as exc:
            if self.url.scheme == "tcpin":
                raise
            self._unavailable(str(exc))
        except OSError as exc:
            self._unavailable(f"cannot open {self.url}: {exc}")

    @property
    def local_port(self) -> int | None:
        """The port bound by ``udpin``/``tcpin`` (useful with port 0), else None."""
        if self.transport is None or self.url.scheme not in ("udpin", "tcpin"):
            return None
        return self.transport.local_port

    @property
    def connected(self) -> bool:
        """A ``tcpin`` client has connected (always True for the other schemes)."""
        return self.url.scheme != "tcpin" or bool(self.transport and self.transport.connections)

    def accept(self, timeout_s: float) -> bool:
        """``tcpin``: wait up to ``timeout_s`` [s] for the client; True once connected."""
        if not self.connected and self.transport is not None:
            self.transport.accept(timeout_s)
        return self.connected

    def _unavailable(self, reason: str) -> None:
        if self.url.scheme in ("tcp", "tcpin") or self.transport is None:
            self.available = False
        self._warn(
            f"MAVLink peer {self.url} unavailable ({reason}); the run continues without it",
            MavlinkUnavailableWarning,
        )

    def write(self, buf: bytes) -> None:
        """Send one encoded packet (called by ``self.mav``); errors warn once, never raise."""
        if self.available and self.transport is not None:
            self.profile.lap("encode")
            self.transport.send(buf)
            self.profile.lap("send")

    def send(self, message) -> None:
        """Send a pymavlink message object."""
        self.mav.send(message)

    def send_fields(self, packer: FramePacker, fields: dict) -> None:
        """Send one message from its fields, packed by ``packer``
        (:class:`telemetry.mavlink.fast_frames.FramePacker`): the bytes and the sequence
        number of ``self.mav.<message>_send(**fields)``, at a fraction of its cost."""
        mav = self.mav
        if mav.signing.sign_outgoing:
            mav.send(packer.message_class(**fields))
            return
        frame = packer.frame(mav, fields)
        self.write(frame)
        mav.seq = (mav.seq + 1) % 256
        mav.total_packets_sent += 1
        mav.total_bytes_sent += len(frame)

    def receive(self, timeout_s: float = 0.0) -> list:
        """Messages that arrive within ``timeout_s`` [s, wall clock] (0: only those waiting).

        Returns as soon as at least one message has been decoded, or at the timeout; bad and
        unknown frames are dropped and counted (:attr:`bad_frames`, :attr:`unknown_frames`).
        """
        deadline = time.monotonic() + max(0.0, timeout_s)
        messages: list = []
        lap = self.profile.lap
        while True:
            live = self.transport is not None and self.available and self.connected
            if live and timeout_s > 0:  # returns at once if bytes are already waiting
                self.transport.wait(deadline - time.monotonic())
                lap("wait")
            if live:
                received = self.transport.receive()
                lap("receive")
                for _, data in received:
                    messages.extend(self._good(split_frames(self.mav, data)))
                    if not self.transport.stream and self.mav.buf_len():
                        self.bad_frames += 1  # a datagram ending in a truncated frame
                        reset_parser(self.mav)
                lap("decode")
            remaining = deadline - time.monotonic()
            if messages or remaining <= 0 or not live or not self.available:
                return messages

    def _good(self, messages: list) -> list:
        """``messages`` without the bad and unknown frames, counted."""
        good = []
        for message in messages:
            kind = message.get_type()
            if kind == "BAD_DATA":
                self.bad_frames += 1
            elif kind.startswith("UNKNOWN_"):
                self.unknown_frames += 1
            else:
                good.append(message)
        return good

    def close(self) -> None:
        if self.transport is not None:
            self.transport.close()
        self.available = False

    def __enter__(self) -> MavlinkLink:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
