"""The simulated vehicle's MAVLink endpoint: the one service loop of a ground-station link.

Imports nothing from :mod:`auvsim`. :class:`VehicleEndpoint` owns a many-peer
:class:`telemetry.mavlink.transport.Transport` (its sockets) and,
once per call of :meth:`VehicleEndpoint.service` (the vehicle calls it every control
step), reads every waiting datagram, decodes it with a parser per ground station (so a
truncated frame or garbage from one never corrupts another), checks MAVLink 2 signatures
when a key is set, and dispatches: mission messages to a
:class:`telemetry.gcs.mission.MissionProtocol`, parameter messages to a
:class:`telemetry.gcs.params.ParamProtocol`, commands through
:func:`telemetry.gcs.commands.decode_command` to the vehicle's ``apply``. Then it sends
the telemetry that is due (wall-clock intervals, changeable with SET_MESSAGE_INTERVAL).

Streamed messages and default intervals: HEARTBEAT, SYS_STATUS, EXTENDED_SYS_STATE,
BATTERY_STATUS, MISSION_CURRENT 1 Hz;
HOME_POSITION 0.2 Hz; ATTITUDE, LOCAL_POSITION_NED, GLOBAL_POSITION_INT, VFR_HUD,
SERVO_OUTPUT_RAW, SCALED_PRESSURE at ``telemetry_rate_hz`` (field mapping of
:mod:`telemetry.mavlink.messages`). Replies go to the ground station that asked; telemetry
to every ground station heard from in the last ``peer_timeout_s``.

URLs (:func:`parse_endpoint_url`): ``udpin:HOST:PORT`` listens (ground stations connect to
it, any number; e.g. ``mavproxy.py --master udpout:HOST:PORT``); ``udpout:HOST:PORT`` sends
to a ground station listening there (QGroundControl listens on 127.0.0.1:14550 by default)
and answers it and anyone else who writes to the vehicle's socket; ``tcpin:HOST:PORT`` is a
TCP server for any number of ground stations (``mavproxy.py --master tcp:HOST:PORT``, a
QGroundControl TCP link). Give HOST as 127.0.0.1 to listen on loopback only.

Signing (``signing_key``, 32 bytes; :func:`signing_key_from_passphrase` gives MAVProxy's
``signing setup PASSPHRASE`` key): outgoing frames are signed, and incoming frames that
are unsigned or wrongly signed are dropped and counted (``signature_rejects``).

``tlog_path``: every frame sent and received, each preceded by its wall-clock time as a
big-endian uint64 [us since the epoch] -- the ``.tlog`` format of MAVProxy and QGC that
``mavlogdump.py`` reads.
"""

from __future__ import annotations

import hashlib
import math
import struct
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from pymavlink.dialects.v20 import common as mavlink

from telemetry.gcs import commands as cmds
from telemetry.gcs import identity as ident
from telemetry.gcs.mission import MissionProtocol
from telemetry.gcs.params import ParamProtocol
from telemetry.mavlink import messages as fields
from telemetry.mavlink.fast_frames import reset_parser
from telemetry.mavlink.geodesy import DEFAULT_ORIGIN
from telemetry.mavlink.transport import (
    MAX_READS,
    MavlinkUrl,
    MavlinkUrlError,
    Transport,
    parse_url,
)

M = mavlink
#: Messages streamed by default, message id -> default interval [s] (None: telemetry rate).
DEFAULT_STREAMS: dict[int, float | None] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 5.0,
    M.MAVLINK_MSG_ID_ATTITUDE: None,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: None,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: None,
    M.MAVLINK_MSG_ID_VFR_HUD: None,
    M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: None,
    M.MAVLINK_MSG_ID_SCALED_PRESSURE: None,
}
REQUESTABLE = (*DEFAULT_STREAMS, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
PEER_TIMEOUT_S = 10.0
TCP_SEND_TIMEOUT_S = 0.5
#: Seconds from the Unix epoch to the MAVLink signing epoch (2015-01-01).
SIGNING_EPOCH_S = 1420070400


def parse_endpoint_url(url: str) -> MavlinkUrl:
    """``udpin:HOST:PORT``, ``udpout:HOST:PORT`` or ``tcpin:HOST:PORT`` (PORT 0 with
    udpin/tcpin: an ephemeral port); :class:`MavlinkUrlError` names the accepted forms."""
    try:
        parsed = parse_url(url)  # the HOST:PORT checks of every link
    except MavlinkUrlError:
        parsed = None
    if parsed is not None and parsed.scheme in ("udpin", "udpout", "tcpin"):
        return parsed
    raise MavlinkUrlError(
        f"MAVLink url = {url!r}: the vehicle endpoint takes udpin:HOST:PORT (listen), "
        "udpout:HOST:PORT (send to a ground station) or tcpin:HOST:PORT (TCP server)"
    )


def signing_key_from_passphrase(passphrase: str) -> bytes:
    """32-byte signing key = SHA-256 of the passphrase (as MAVProxy's ``signing setup``)."""
    return hashlib.sha256(passphrase.encode()).digest()


class VehicleControl(Protocol):
    """What the endpoint needs from the vehicle (implemented by the simulated INFANTE)."""

    armed: bool
    custom_mode: int

    def apply(self, request) -> cmds.Refusal | None:
        """Carry out a decoded request (:mod:`telemetry.gcs.commands`); None = done."""

    def mission_current(self) -> tuple[int, int, int]:
        """``(seq, total, MISSION_STATE)`` for MISSION_CURRENT."""

    def drain_messages(self) -> list:
        """Messages the vehicle wants broadcast (MISSION_ITEM_REACHED, STATUSTEXT)."""

    def battery(self) -> tuple[float, float, float, float, bool]:
        """``(remaining 0..1, power [W], consumed [Wh], capacity [Wh], low)``."""

    def fence_ok(self) -> bool | None:
        """None with no geofence enabled, else whether the vehicle is inside it."""


@dataclass
class _Peer:
    address: tuple
    parser: mavlink.MAVLink
    last_heard_s: float
    system_id: int = 0
    component_id: int = 0
    valid: bool = False  # sent at least one good frame: a ground station, not noise
    stream: bool = False  # tcpin: an accepted TCP connection of the transport


@dataclass
class EndpointStats:
    """Counters of what the endpoint received and dropped."""

    frames_received: int = 0
    bad_frames: int = 0  # garbage, CRC errors, truncated frames
    signature_rejects: int = 0  # unsigned or wrongly signed while signing is on
    commands: int = 0
    by_type: dict = field(default_factory=dict)


class VehicleEndpoint:
    """See the module docstring.

    Parameters
    ----------
    url : str
        ``udpin:HOST:PORT`` or ``udpout:HOST:PORT`` (port 0 with udpin: an ephemeral port,
        see :attr:`port`).
    vehicle : VehicleControl
    params : ParamProtocol
    mission : MissionProtocol
    origin : (lat [deg], lon [deg], alt [m AMSL])
        Geodetic NED origin (home).
    system_id, component_id : int
    telemetry_rate_hz : callable or float
        Rate of the state messages [Hz, wall clock]; a callable is read at every send
        (e.g. a parameter).
    signing_key : bytes, optional
        32-byte MAVLink 2 secret key.
    tlog_path : path, optional
    speed_range_m_s, max_depth_m : command limits (see :func:`decode_command`).
    clock : callable
        Wall clock [s] (``time.monotonic``); the tlog uses ``time.time``.
    impairment : telemetry.mavlink.impairment.LinkImpairment, optional
        Latency, jitter, loss, duplication, reordering of the ground-station link
        (:class:`~telemetry.mavlink.transport.Transport`); its counts in :attr:`stats`.
    water_density_kg_m3, gravity_m_s2 : float
        For SCALED_PRESSURE: the model's water density [kg/m^3] and gravity [m/s^2].
    """

    def __init__(
        self,
        url: str,
        vehicle: VehicleControl,
        params: ParamProtocol,
        mission: MissionProtocol,
        *,
        origin=DEFAULT_ORIGIN,
        system_id: int = 1,
        component_id: int = 1,
        telemetry_rate_hz: float | Callable[[], float] = 10.0,
        signing_key: bytes | None = None,
        tlog_path: str | Path | None = None,
        speed_range_m_s=cmds.DEFAULT_SPEED_RANGE_M_S,
        max_depth_m: float | Callable[[], float] = cmds.DEFAULT_MAX_DEPTH_M,
        peer_timeout_s: float = PEER_TIMEOUT_S,
        clock: Callable[[], float] = time.monotonic,
        impairment=None,
        water_density_kg_m3: float,
        gravity_m_s2: float,
    ):
        self.url = parse_endpoint_url(url)
        if signing_key is not None and len(signing_key) != 32:
            raise ValueError(f"signing_key: expected 32 bytes, got {len(signing_key)}")
        self.vehicle, self.params, self.mission = vehicle, params, mission
        self.origin = tuple(float(v) for v in origin)
        self.system_id, self.component_id = int(system_id), int(component_id)
        self._rate = telemetry_rate_hz if callable(telemetry_rate_hz) else lambda: telemetry_rate_hz
        self._max_depth = max_depth_m if callable(max_depth_m) else lambda: max_depth_m
        self.speed_range_m_s = speed_range_m_s
        self.peer_timeout_s = float(peer_timeout_s)
        self.clock = clock
        self.water = (float(water_density_kg_m3), float(gravity_m_s2))  # SCALED_PRESSURE
        self.stats = EndpointStats()
        self.signing = mavlink.MAVLinkSigning()
        if signing_key is not None:
            self.signing.secret_key = bytes(signing_key)
            self.signing.sign_outgoing = True
            self.signing.allow_unsigned_callback = lambda mav, msg_id: False
            self.signing.timestamp = int((time.time() - SIGNING_EPOCH_S) * 1e5)
        self.encoder = mavlink.MAVLink(None, self.system_id, self.component_id)
        self.encoder.signing = self.signing
        self.intervals_s: dict[int, float | None] = dict(DEFAULT_STREAMS)
        self._next_due: dict[int, float] = {}
        self.peers: dict[tuple, _Peer] = {}
        self._tlog = None
        self._row: Mapping[str, float] | None = None
        self._t_s = 0.0
        self._last_gcs_s: float | None = None  # wall clock of the last good frame
        # udpout: an ephemeral port (loopback for a loopback target) that also answers
        # whoever writes to it; lost TCP ground stations are forgotten with their parser;
        # UDP errors (nobody listening yet, network unreachable) are ignored: telemetry
        # is lossy by nature and the vehicle keeps flying.
        self.transport = Transport(
            self.url,
            many_peers=True,
            send_timeout_s=TCP_SEND_TIMEOUT_S,
            on_error=lambda address, reason: self._forget(address),
            impairment=impairment,
            clock=clock,
        )
        self._target = self.transport.target
        # Opened once the socket is bound: a port in use leaves no empty .tlog behind.
        try:
            self._tlog = open(tlog_path, "wb") if tlog_path is not None else None  # noqa: SIM115
        except OSError:
            self.transport.close()
            raise

    @property
    def port(self) -> int:
        """Local port of the socket (the one to connect to for ``udpin:HOST:0``)."""
        return self.transport.local_port

    # ------------------------------------------------------------------ sending
    def _write(self, data: bytes, address) -> None:
        self.transport.send(data, address)

    def _log(self, data: bytes) -> None:
        if self._tlog is not None:
            self._tlog.write(struct.pack(">Q", int(time.time() * 1e6)) + data)

    def send(self, msg, peer=None) -> None:
        """Send a message to one peer address, or to every live peer (``None``)."""
        data = bytes(msg.pack(self.encoder))
        self.encoder.seq = (self.encoder.seq + 1) % 256  # as MAVLink.send does; pack does not
        self._log(data)
        addresses = [peer] if peer is not None else self._addresses()
        for address in addresses:
            self._write(data, address)

    def _addresses(self) -> list:
        now = self.clock()
        for address, peer in list(self.peers.items()):
            if not peer.stream and now - peer.last_heard_s > 60.0:
                del self.peers[address]  # silent for a minute: forget it (and its parser)
        live = [
            a
            for a, p in self.peers.items()
            if p.stream or (p.valid and now - p.last_heard_s <= self.peer_timeout_s)
        ]
        if self._target is not None and self._target not in live:
            live.append(self._target)
        return live

    # ------------------------------------------------------------------ receiving
    def _peer(self, address, now_s, stream=False) -> _Peer:
        peer = self.peers.get(address)
        if peer is None:
            parser = mavlink.MAVLink(None, self.system_id, self.component_id)
            parser.robust_parsing = True
            parser.signing = self.signing
            peer = self.peers[address] = _Peer(address, parser, now_s, stream=stream)
        peer.last_heard_s = now_s
        return peer

    def _drop(self, address) -> None:
        """Forget a ground station (and close its TCP connection)."""
        self.transport.drop(address)
        self._forget(address)

    def _forget(self, address) -> None:
        if address is not None:
            self.peers.pop(address, None)

    def receive(self) -> list[tuple[tuple, object]]:
        """``(address, message)`` of the frames waiting (at most
        :data:`telemetry.mavlink.transport.MAX_READS` reads per socket), decoded and
        signature-checked. New TCP ground stations are accepted first."""
        now = self.clock()
        for address in self.transport.accept(0.0):
            self._peer(address, now, stream=True).valid = True
        out = []
        for address, data in self.transport.receive(MAX_READS):  # a flood cannot stall
            peer = self._peer(address, now, stream=self.transport.stream)
            if peer.stream:  # a byte stream: frames may span reads, keep the buffer
                out += self._parse(peer, data)
                continue
            parser = peer.parser  # each datagram holds whole frames: drop any leftover
            reset_parser(parser)
            out += self._parse(peer, data)
            if parser.buf_len() > 0:
                self.stats.bad_frames += 1  # a truncated frame at the end of the datagram
        return out

    def _parse(self, peer: _Peer, data: bytes) -> list:
        """Decode ``data`` with the peer's parser; count bad frames and signature rejects."""
        rejects_before = self.signing.reject_count + self.signing.badsig_count
        messages = peer.parser.parse_buffer(data) or []
        rejected = self.signing.reject_count + self.signing.badsig_count - rejects_before
        self.stats.signature_rejects += rejected
        out = []
        for msg in messages:
            if msg.get_type() == "BAD_DATA":
                if "signature" not in str(getattr(msg, "reason", "")).lower():
                    self.stats.bad_frames += 1
                continue
            self.stats.frames_received += 1
            kind = msg.get_type()
            self.stats.by_type[kind] = self.stats.by_type.get(kind, 0) + 1
            self._log(bytes(msg.get_msgbuf()))
            peer.system_id, peer.component_id = msg.get_srcSystem(), msg.get_srcComponent()
            peer.valid = True
            self._last_gcs_s = self.clock()
            out.append((peer.address, msg))
        return out

    def silence_s(self) -> float | None:
        """Wall-clock seconds since the last good frame from any ground station (None:
        none heard yet): the vehicle's link-loss failsafe reads it."""
        return None if self._last_gcs_s is None else self.clock() - self._last_gcs_s

    # ------------------------------------------------------------------ dispatch
    def _for_us(self, msg) -> bool:
        return getattr(msg, "target_system", 0) in (0, self.system_id)

    def _handle(self, address, msg, now_s) -> None:
        kind = msg.get_type()
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            if self._for_us(msg):
                self._command(address, msg)
            return
        if kind == "SET_POSITION_TARGET_LOCAL_NED":
            if self._for_us(msg):
                decoded = cmds.decode_position_target(msg, self._max_depth())
                refusal = decoded if isinstance(decoded, cmds.Refusal) else None
                for request in [] if refusal else decoded:
                    refusal = refusal or self.vehicle.apply(request)
                if refusal is not None:
                    self.send(ident.statustext(refusal.reason), address)
            return
        if kind == "FILE_TRANSFER_PROTOCOL":
            if msg.target_system == self.system_id:
                self.send(ident.ftp_reply(msg), address)
            return
        if kind == "SET_MODE":
            if msg.target_system == self.system_id:
                main, sub = ident.px4_main_sub(msg.custom_mode)
                request = cmds.decode_command(M.MAV_CMD_DO_SET_MODE, [msg.base_mode, main, sub])
                refusal = request if isinstance(request, cmds.Refusal) else None
                refusal = refusal or self.vehicle.apply(request)
                if refusal is not None:
                    self.send(ident.statustext(refusal.reason), address)
            return
        if kind.startswith("MISSION_"):
            replies = self.mission.handle(msg, address, now_s)
        elif kind.startswith("PARAM_"):
            replies = self.params.handle(msg, address)
        else:
            return  # HEARTBEAT of a GCS, SYSTEM_TIME, REQUEST_DATA_STREAM, ...
        for partner, reply in replies:
            self.send(reply, partner)

    def _command(self, address, msg) -> None:
        self.stats.commands += 1
        request = cmds.decode_command(
            msg.command, cmds.command_params(msg), streamed=tuple(DEFAULT_STREAMS),
            requestable=REQUESTABLE, speed_range_m_s=self.speed_range_m_s,
            max_depth_m=self._max_depth(), origin_alt_m=self.origin[2],
        )  # fmt: skip
        refusal, after = None, None
        if isinstance(request, cmds.Refusal):
            refusal = request
        elif isinstance(request, cmds.SetMessageInterval):
            self._set_interval(request)
        elif isinstance(request, cmds.RequestMessage):
            after = self._build(request.message_id)
        else:
            refusal = self.vehicle.apply(request)
        result = M.MAV_RESULT_ACCEPTED if refusal is None else refusal.result
        ack = M.MAVLink_command_ack_message(
            msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )
        self.send(ack, address)
        if refusal is not None:
            self.send(ident.statustext(refusal.reason), address)
        if after is not None:
            self.send(after, address)

    def _set_interval(self, request: cmds.SetMessageInterval) -> None:
        if request.interval_us == 0:
            self.intervals_s[request.message_id] = DEFAULT_STREAMS[request.message_id]
        elif request.interval_us < 0:
            self.intervals_s[request.message_id] = math.inf
        else:
            self.intervals_s[request.message_id] = request.interval_us * 1e-6
        self._next_due.pop(request.message_id, None)

    def interval_s(self, message_id: int) -> float:
        """Current interval of a streamed message [s] (inf: disabled)."""
        value = self.intervals_s[message_id]
        return 1.0 / max(self._rate(), 1e-9) if value is None else value

    # ------------------------------------------------------------------ telemetry
    def _build(self, message_id: int):
        """The message ``message_id`` now, or None if there is no state row yet."""
        v, t = self.vehicle, self._t_s
        if message_id == M.MAVLINK_MSG_ID_HEARTBEAT:
            return ident.heartbeat(v.armed, v.custom_mode)
        if message_id == M.MAVLINK_MSG_ID_SYS_STATUS:
            s = self.stats
            drops = s.bad_frames + s.signature_rejects
            total = max(1, s.frames_received + drops)
            remaining, power_w, _, _, low = v.battery()
            return ident.sys_status(
                drops, int(round(10000 * drops / total)), battery=(remaining, power_w, low),
                fence=v.fence_ok(),
            )  # fmt: skip
        if message_id == M.MAVLINK_MSG_ID_BATTERY_STATUS:
            return ident.battery_status(*v.battery())
        if message_id == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return ident.autopilot_version(self.system_id)
        if message_id == M.MAVLINK_MSG_ID_HOME_POSITION:
            return ident.home_position(self.origin, t)
        if message_id == M.MAVLINK_MSG_ID_MISSION_CURRENT:
            seq, total, state = v.mission_current()
            return M.MAVLink_mission_current_message(seq, total, state, 0)
        row = self._row
        if row is None:
            return None
        if message_id == M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            return ident.extended_sys_state(float(row["down_m"]), float(row["u_m_s"]))
        if message_id == M.MAVLINK_MSG_ID_ATTITUDE:
            return M.MAVLink_attitude_message(**fields.attitude_fields(t, row))
        if message_id == M.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
            return M.MAVLink_local_position_ned_message(**fields.local_position_ned_fields(t, row))
        if message_id == M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            return M.MAVLink_global_position_int_message(
                **fields.global_position_int_fields(t, row, self.origin)
            )
        if message_id == M.MAVLINK_MSG_ID_VFR_HUD:
            return M.MAVLink_vfr_hud_message(**fields.vfr_hud_fields(row, self.origin[2]))
        if message_id == M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW:
            return M.MAVLink_servo_output_raw_message(**fields.servo_output_raw_fields(t, row))
        if message_id == M.MAVLINK_MSG_ID_SCALED_PRESSURE:
            return M.MAVLink_scaled_pressure_message(
                **fields.scaled_pressure_fields(t, row, *self.water)
            )
        return None

    def _send_due(self, now_s: float) -> None:
        for message_id in self.intervals_s:
            interval = self.interval_s(message_id)
            due = self._next_due.get(message_id, now_s)
            if now_s < due or not math.isfinite(interval):
                continue
            msg = self._build(message_id)
            if msg is not None:
                self.send(msg)
            # keep the phase, but never queue a burst after a stall
            self._next_due[message_id] = max(due + interval, now_s)

    # ------------------------------------------------------------------ the loop body
    def service(self, t_s: float, row: Mapping[str, float] | None) -> None:
        """One pass: receive and answer everything waiting, time out stalled uploads,
        broadcast the vehicle's events, send the telemetry that is due.

        ``t_s`` is simulation time (message timestamps), ``row`` the latest state
        (:data:`telemetry.record.STATE_CHANNELS` by name).
        """
        now = self.clock()
        self._t_s, self._row = float(t_s), row
        for address, msg in self.receive():
            self._handle(address, msg, now)
        for partner, reply in self.mission.tick(now):
            self.send(reply, partner)
        for msg in self.vehicle.drain_messages():
            self.send(msg)
        self._send_due(now)

    def close(self) -> None:
        for address in list(self.peers):
            self._drop(address)
        self.transport.close()
        if self._tlog is not None:
            self._tlog.close()
            self._tlog = None

    def __enter__(self) -> VehicleEndpoint:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
