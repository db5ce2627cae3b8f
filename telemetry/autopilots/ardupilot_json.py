"""ArduPilot JSON SITL physics backend: the simulated vehicle as ArduPilot SITL's world.

Imports nothing from :mod:`auvsim`. ArduPilot has no MAVLink HIL any more; its SITL
(``sim_vehicle.py --model JSON:127.0.0.1``) talks to an external physics program over UDP
(``libraries/SITL/examples/JSON/readme.md`` and ``SIM_JSON.cpp`` in ArduPilot):

- SITL -> physics, to our port 9002: binary little-endian ``uint16 magic, uint16
  frame_rate, uint32 frame_count, uint16 pwm[n]`` -- magic 18458 with 16 PWM values (40
  bytes) or magic 29569 with 32 (72 bytes, ``SERVO_32_ENABLE = 1``); :func:`parse_servo_packet`.
- physics -> SITL, to the address the packet came from: one JSON object per frame,
  preceded and terminated by ``"\\n"`` (:func:`state_json`): ``timestamp`` [s, absolute
  physics time], ``imu.gyro`` [rad/s, body FRD], ``imu.accel_body`` [m/s^2, body FRD,
  specific force], ``position`` [m, NED], ``velocity`` [m/s, NED], ``attitude`` [rad, ZYX
  roll/pitch/yaw] and ``quaternion`` (w, x, y, z, body -> NED). SITL versions that know
  ``quaternion`` use it; older ones read ``attitude``. The JSON is compact (no space after
  ``:`` or ``,``): SITL's hand-written parser reads a vector with ``sscanf("[%f, %f, %f]")``
  right after ``"key":`` and would fail on a space before ``[``.

Lockstep: SITL sends one servo packet, waits for the reply, sends the next. The physics
advances :func:`physics_steps` steps per new frame -- ``ceil(1 / (frame_rate * dt))``
physics steps of ``dt``, never fewer than one -- so the reply's ``timestamp`` advances by
exactly that many ``dt`` (with ``dt`` = 10 ms: 50 Hz -> 20 ms, 400 Hz -> 10 ms; SITL then
runs at the achieved step, see ``adjust_frame_time`` in ``SIM_JSON.cpp``). :class:`FrameTracker`
classifies ``frame_count``: a repeat is a duplicate (SITL re-sends when it hears nothing;
answer with the last state, do not step), a decrease is a SITL restart (reset the vehicle).

ArduSub (:class:`SubMixer`, ``telemetry/autopilots/ardusub/infante.parm``): ArduSub has
only thruster frames, so auvsim demixes one. With ``FRAME_CONFIG 4`` (SimpleROV-3,
``AP_Motors6DOF.cpp``: motor 1 = forward - yaw, motor 2 = forward + yaw, motor 3 =
-throttle) each motor output ``n_i`` normalised from its PWM range (1100..1500..1900 us:
(pwm - 1500) / 400) gives forward ``(n1 + n2) / 2`` -> thrust, yaw ``(n2 - n1) / 2`` ->
rudder (sign -1: ArduSub's yaw right turns the nose to starboard) and climb ``-n3`` ->
stern plane (sign +1: climb = nose up), each with its own sign and scale. The shipped
``infante.parm`` uses SimpleROV-5 (``FRAME_CONFIG`` 6, :class:`SubFinMixer`): the same three
plus AUTO's lateral request on motor 5, which keeps the propeller ahead there.

Channel map for Rover / Plane (:data:`SITL_CHANNEL_MAP`, 0-based index ``i`` =
``SERVO{i+1}``): SERVO1 rudder, SERVO2 stern plane, SERVO3 thrust (the order of
:mod:`telemetry.mavlink.messages`'s
SERVO_OUTPUT_RAW). PWM -> normalised ``(pwm - 1500) / 500`` -> :class:`telemetry.mavlink.messages.
ActuatorScaling` (fin = value * 45 deg; thrust = value * 1500 N forward, * 500 N reverse).
The rudder sign is flipped: PWM above 1500 (ArduPilot's "steer/yaw right") turns the nose
to starboard, which is a negative INFANTE rudder (docs/design.md §2). PWM 0 or 65535 (output
disabled) keeps that actuator's previous command. ArduPilot SERVOn_FUNCTION to match: Rover
SERVO1_FUNCTION = 26 (GroundSteering, its default) and SERVO3_FUNCTION = 70 (Throttle, its
default); Plane SERVO1_FUNCTION = 21 (Rudder), SERVO2_FUNCTION = 19 (Elevator),
SERVO3_FUNCTION = 70 with SERVO3_MIN = 1500 (Plane's throttle is not centred: idle at
1100 us would be 400 N astern).
"""

from __future__ import annotations

import errno
import math
import select
import socket
import struct
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from telemetry.attitude import attitude_quaternion
from telemetry.autopilots.autopilot_io import (
    ChannelMap,
    command_from_controls,
    specific_force_body,
)
from telemetry.mavlink.impairment import bounded_wait
from telemetry.mavlink.messages import (
    DEFAULT_SCALING,
    check_row,
    ned_velocity_m_s,
    normalised_from_pwm,
)
from telemetry.step_profile import StepProfile

DEFAULT_BIND = "127.0.0.1"
DEFAULT_PORT = 9002
MAGIC_16 = 18458
MAGIC_32 = 29569
#: magic -> packet layout (little-endian) and number of PWM values.
PACKET_FORMATS = {
    MAGIC_16: struct.Struct("<HHI16H"),
    MAGIC_32: struct.Struct("<HHI32H"),
}
_PWM_UNUSED = (0, 65535)
#: The PWM an ArduPilot output can carry [us] (SERVOn_MIN/MAX and RCn_MIN/MAX are bounded
#: well inside it), besides 0 and 65535 (output off): a packet with any other value is not
#: ArduPilot's, whatever its magic and length.
PWM_PLAUSIBLE_US = (400, 2600)
#: The highest frame rate (``SIM_RATE_HZ``) a servo packet may ask for [Hz].
MAX_FRAME_RATE_HZ = 10_000
#: A SITL started for a physics backend sends frame 0 until its first state frame comes
#: back (``frame_counter`` counts the state frames received): the highest first frame
#: count of a SITL that is not already flying with another backend (``max_first_frame``).
FRESH_SITL_MAX_FRAME = 100
#: SERVO1 rudder, SERVO2 stern plane, SERVO3 thrust (module docstring).
SITL_CHANNEL_MAP = ChannelMap(rudder=0, stern=1, thrust=2)


@dataclass(frozen=True)
class PwmRange:
    """One output's PWM range [us]: ``(pwm - trim) / (max - trim)`` above trim, ``/ (trim -
    min)`` below, clipped to [-1, 1]; 0 and 65535 (output off) give NaN."""

    min_us: float = 1100.0
    trim_us: float = 1500.0
    max_us: float = 1900.0

    def __post_init__(self):
        if not (0 < self.min_us < self.trim_us < self.max_us < 65535):
            raise ValueError(
                f"PWM range {self.min_us:g} / {self.trim_us:g} / {self.max_us:g} us: expected "
                "0 < min < trim < max"
            )

    def normalised(self, pwm_us: float) -> float:
        if pwm_us in _PWM_UNUSED:
            return math.nan
        if pwm_us >= self.trim_us:
            value = (pwm_us - self.trim_us) / (self.max_us - self.trim_us)
        else:
            value = (pwm_us - self.trim_us) / (self.trim_us - self.min_us)
        return max(-1.0, min(1.0, value))


#: ArduSub's motor range (``MOT_PWM_MIN`` / ``MOT_PWM_MAX`` defaults).
ARDUSUB_PWM = PwmRange()


@dataclass(frozen=True)
class SubMixer:
    """INFANTE's rudder, stern plane and thrust from ArduSub SimpleROV-3 motor outputs.

    Module docstring for the frame. ``motors`` are the 0-based SERVO indices of motors 1,
    2, 3; ``*_sign`` (+-1) and ``*_scale`` (> 0) apply to the demixed yaw, climb and forward
    values in [-1, 1] before :class:`telemetry.mavlink.messages.ActuatorScaling` (fin = value *
    45 deg, thrust = value * 1500 N forward / 500 N astern).
    """

    motors: tuple[int, int, int] = (0, 1, 2)
    pwm: PwmRange = ARDUSUB_PWM
    rudder_sign: float = -1.0
    stern_sign: float = 1.0
    thrust_sign: float = 1.0
    rudder_scale: float = 1.0
    stern_scale: float = 1.0
    thrust_scale: float = 1.0

    def __post_init__(self):
        kind, count = type(self).__name__, len(type(self).motors)
        if len(set(self.motors)) != count or not all(
            isinstance(i, int) and 0 <= i < 32 for i in self.motors
        ):
            raise ValueError(f"{kind}.motors = {self.motors!r}: {count} different SERVO indices")
        for name in ("rudder", "stern", "thrust"):
            sign, scale = getattr(self, f"{name}_sign"), getattr(self, f"{name}_scale")
            if sign not in (1.0, -1.0):
                raise ValueError(f"{kind}.{name}_sign = {sign!r}: expected +-1")
            if not (math.isfinite(scale) and scale > 0):
                raise ValueError(f"{kind}.{name}_scale = {scale!r}: expected a value > 0")

    def demix(self, pwm: Sequence[int]) -> tuple[float, float, float]:
        """(yaw, climb, forward) in [-1, 1] of the motor PWM outputs (NaN: output off)."""
        self._check_outputs(pwm)
        normalised, (i1, i2, i3) = self.pwm.normalised, self.motors
        n1, n2, n3 = normalised(pwm[i1]), normalised(pwm[i2]), normalised(pwm[i3])
        return (n2 - n1) / 2.0, -n3, (n1 + n2) / 2.0

    def _check_outputs(self, pwm: Sequence[int]) -> None:
        if max(self.motors) >= len(pwm):
            raise ValueError(
                f"mixer uses SERVO{max(self.motors) + 1} but the packet has {len(pwm)} outputs"
            )

    def command(
        self, pwm: Sequence[int], scaling=DEFAULT_SCALING, previous=None
    ) -> tuple[float, float, float]:
        """(rudder [rad], stern [rad], thrust [N]); an output that is off keeps ``previous``."""
        old = previous or (0.0, 0.0, 0.0)
        yaw, climb, forward = self.demix(pwm)
        fin = scaling.fin_angle_rad
        finite = math.isfinite
        return (
            fin(self.rudder_sign * self.rudder_scale * yaw) if finite(yaw) else old[0],
            fin(self.stern_sign * self.stern_scale * climb) if finite(climb) else old[1],
            scaling.thrust_n(self.thrust_sign * self.thrust_scale * forward)
            if finite(forward)
            else old[2],
        )


@dataclass(frozen=True)
class SubFinMixer(SubMixer):
    """INFANTE's fins and propeller from ArduSub SimpleROV-5 motor outputs (``FRAME_CONFIG``
    6), for AUTO and GUIDED as well as the pilot modes.

    SimpleROV-5 (``AP_Motors6DOF.cpp``): motor 1 = forward - yaw, motor 2 = forward + yaw,
    motors 3 and 4 = -throttle +- roll, motor 5 = lateral. With ``lat`` = n5 and ``fwd`` =
    (n1 + n2) / 2 (all in [-1, 1]):

    - yaw = (n2 - n1) / 2 -> rudder: ArduSub's own yaw loop steers. In AUTO its heading
      target (``WP_YAW_BEHAVIOR 4``, ``infante_mission.parm``) points from the hull at the
      position controller's target, so the turn at a corner and the cross-track
      correction are in it; the lateral request is not made into rudder (a fin-steered hull
      has no lateral force, and rudder from it was cancelled by that yaw loop);
    - climb = -(n3 + n4) / 2 -> stern plane (the roll difference has no actuator);
    - forward = max(fwd, ``min_forward``) while motor 5 is off its centre (only a position
      controller, AUTO or GUIDED, moves it), else fwd -> propeller: ArduSub brakes astern
      when its target stops at a waypoint or lies behind the hull, and a hull without way
      on cannot turn (its fins need flow), so in those modes the propeller keeps it moving.
      ``min_forward`` 0.12 (180 N): 1.3 m/s straight ahead, and with 15 deg of rudder a
      9 deg/s turn, above ``ATC_RATE_Y_MAX`` 8 (``infante.parm``; docs/ardusub.md,
      "Corners").

    With ``lat`` = 0 (every pilot mode: STABILIZE, ALT_HOLD) it is :class:`SubMixer`,
    astern included. ``motors`` are the 0-based SERVO indices of motors 1..5.
    """

    motors: tuple[int, int, int, int, int] = (0, 1, 2, 3, 4)
    min_forward: float = 0.12

    def __post_init__(self):
        super().__post_init__()
        if not (math.isfinite(self.min_forward) and 0.0 <= self.min_forward <= 1.0):
            raise ValueError(f"SubFinMixer.min_forward = {self.min_forward!r}: expected 0..1")

    def demix(self, pwm: Sequence[int]) -> tuple[float, float, float]:
        """(yaw, climb, forward) in [-1, 1] of the motor PWM outputs (NaN: output off)."""
        self._check_outputs(pwm)
        normalised = self.pwm.normalised
        n1, n2, n3, n4, lat = [normalised(pwm[i]) for i in self.motors]
        fwd = (n1 + n2) / 2.0
        forward = max(fwd, self.min_forward) if lat != 0.0 else fwd
        return (n2 - n1) / 2.0, -(n3 + n4) / 2.0, forward


@dataclass(frozen=True)
class DirectMap:
    """Rover / Plane: one servo output per actuator (:data:`SITL_CHANNEL_MAP`)."""

    channel_map: ChannelMap

    def command(self, pwm, scaling=DEFAULT_SCALING, previous=None):
        return command_from_pwm(pwm, self.channel_map, scaling, previous)


class SitlTimeoutWarning(RuntimeWarning):
    """ArduPilot SITL sent no servo packet within the timeout; fail-safe command used."""


class SitlPacketWarning(RuntimeWarning):
    """A UDP packet that is not an ArduPilot servo packet was ignored."""


class SitlEndpointError(ValueError):
    """The UDP endpoint cannot be opened (bad address, port in use)."""


# ============================================================================ protocol
@dataclass(frozen=True)
class ServoPacket:
    """One SITL output frame.

    Attributes
    ----------
    frame_rate : int
        Physics rate SITL asks for [Hz] (``SIM_RATE_HZ``).
    frame_count : int
        Increments per frame; repeats on a re-send, restarts with SITL.
    pwm : tuple of int
        16 or 32 servo outputs [us].
    """

    frame_rate: int
    frame_count: int
    pwm: tuple[int, ...]


def parse_servo_packet(data: bytes) -> ServoPacket:
    """Decode a SITL servo packet (module docstring).

    Raises
    ------
    ValueError
        Unknown magic, or a length that does not match the magic's layout.
    """
    layout = PACKET_FORMATS.get(data[0] | data[1] << 8) if len(data) >= 2 else None
    if layout is None:
        expected = ", ".join(f"{m} ({f.size} bytes)" for m, f in PACKET_FORMATS.items())
        if len(data) < 2:
            raise ValueError(f"servo packet of {len(data)} bytes: expected magic {expected}")
        (magic,) = struct.unpack_from("<H", data)
        raise ValueError(f"servo packet magic {magic} ({len(data)} bytes): expected {expected}")
    if len(data) != layout.size:
        (magic,) = struct.unpack_from("<H", data)
        raise ValueError(
            f"servo packet magic {magic} has {len(data)} bytes: expected {layout.size} bytes"
        )
    _, frame_rate, frame_count, *pwm = layout.unpack(data)
    if frame_rate > MAX_FRAME_RATE_HZ:
        raise ValueError(
            f"servo packet frame rate {frame_rate} Hz: expected at most {MAX_FRAME_RATE_HZ} Hz"
        )
    low, high = PWM_PLAUSIBLE_US
    for i, value in enumerate(pwm):
        if not (low <= value <= high or value in _PWM_UNUSED):
            raise ValueError(
                f"servo packet SERVO{i + 1} = {value} us: expected {low}..{high} us, or 0 / "
                "65535 (output off)"
            )
    return ServoPacket(frame_rate, frame_count, tuple(pwm))


def servo_packet_bytes(frame_rate: int, frame_count: int, pwm: Sequence[int]) -> bytes:
    """Encode a servo packet as SITL does (16 PWM values: magic 18458, 32: magic 29569)."""
    magic = {16: MAGIC_16, 32: MAGIC_32}.get(len(pwm))
    if magic is None:
        raise ValueError(f"{len(pwm)} PWM values: expected 16 or 32")
    return PACKET_FORMATS[magic].pack(magic, frame_rate, frame_count, *pwm)


def state_fields(t_s: float, row: Mapping[str, float]) -> dict:
    """The JSON object SITL reads for one state row (module docstring).

    ``row`` carries the ``auvsim.runs.loop.STATE_CHANNELS`` names and optionally the
    accelerometer's ``acc_x_m_s2`` ... (else the quasi-static specific force, see
    :func:`telemetry.autopilots.autopilot_io.specific_force_body`). Body velocity (u, v, w)
    is rotated into NED.
    """
    check_row(row)
    roll, pitch, yaw = (float(row[k]) for k in ("roll_rad", "pitch_rad", "yaw_rad"))
    x, y, z, w = attitude_quaternion(row)
    return {
        "timestamp": float(t_s),
        "imu": {
            "gyro": [float(row["p_rad_s"]), float(row["q_rad_s"]), float(row["r_rad_s"])],
            "accel_body": [float(a) for a in specific_force_body(row)],
        },
        "position": [float(row["north_m"]), float(row["east_m"]), float(row["down_m"])],
        "velocity": [float(v) for v in ned_velocity_m_s(row)],
        "attitude": [roll, pitch, yaw],
        "quaternion": [w, x, y, z],
    }


#: The text of :func:`state_json`, field by field in :func:`state_fields`' order.
_STATE_TEMPLATE = (
    '\n{"timestamp":%s,"imu":{"gyro":[%s,%s,%s],"accel_body":[%s,%s,%s]},'
    '"position":[%s,%s,%s],"velocity":[%s,%s,%s],"attitude":[%s,%s,%s],'
    '"quaternion":[%s,%s,%s,%s]}\n'
)
_STATE_NAMES = (
    "timestamp", *(f"imu.gyro[{i}]" for i in range(3)), *(f"imu.accel_body[{i}]" for i in range(3)),
    *(f"{k}[{i}]" for k in ("position", "velocity", "attitude") for i in range(3)),
    *(f"quaternion[{i}]" for i in range(4)),
)  # fmt: skip


def state_json(t_s: float, row: Mapping[str, float]) -> bytes:
    """One SITL input frame: ``b"\\n" + compact JSON of :func:`state_fields` + b"\\n"``.

    The text is ``json.dumps(state_fields(t_s, row), separators=(",", ":"))``'s, written
    directly (each float as its ``repr``, as :mod:`json` writes it) at a fraction of its cost.

    Raises
    ------
    ValueError
        A value is not finite (JSON has no NaN or infinity); names the field.
    """
    check_row(row)  # the values of state_fields(t_s, row), in its order, without the dict
    x, y, z, w = attitude_quaternion(row)
    values = (
        float(t_s), float(row["p_rad_s"]), float(row["q_rad_s"]), float(row["r_rad_s"]),
        *specific_force_body(row).tolist(),
        float(row["north_m"]), float(row["east_m"]), float(row["down_m"]),
        *ned_velocity_m_s(row).tolist(),
        float(row["roll_rad"]), float(row["pitch_rad"]), float(row["yaw_rad"]), w, x, y, z,
    )  # fmt: skip
    if not all(map(math.isfinite, values)):
        bad = next(n for n, v in zip(_STATE_NAMES, values, strict=True) if not math.isfinite(v))
        raise ValueError(f"state JSON field {bad} at t = {t_s!r} s is not finite: {values!r}")
    return (_STATE_TEMPLATE % tuple(map(float.__repr__, values))).encode("ascii")


def command_from_pwm(
    pwm: Sequence[int],
    channel_map: ChannelMap = SITL_CHANNEL_MAP,
    scaling=DEFAULT_SCALING,
    previous=None,
) -> tuple[float, float, float]:
    """(rudder [rad], stern [rad], thrust [N]) of SITL's PWM outputs [us].

    PWM 0 or 65535 keeps that actuator's ``previous`` command (default 0).
    """
    highest = max(channel_map.rudder, channel_map.stern, channel_map.thrust)
    if highest >= len(pwm):
        raise ValueError(
            f"channel map uses SERVO{highest + 1} but the packet has {len(pwm)} outputs"
        )
    controls = [math.nan if p in _PWM_UNUSED else normalised_from_pwm(p) for p in pwm]
    return command_from_controls(controls, True, channel_map, scaling, previous)


def physics_steps(frame_rate_hz: float, timestep_s: float) -> int:
    """Physics steps per SITL frame: ``ceil(1 / (frame_rate * dt))``, at least 1.

    A frame rate of 0 (not set) counts as one step.
    """
    if not (math.isfinite(timestep_s) and timestep_s > 0):
        raise ValueError(f"timestep_s = {timestep_s!r}: expected a finite value > 0 s")
    if frame_rate_hz <= 0:
        return 1
    return max(1, math.ceil(1.0 / (frame_rate_hz * timestep_s) - 1e-9))


class FrameTracker:
    """Classify SITL frame counts: ``"new"``, ``"duplicate"`` or ``"reset"``.

    The first frame is new; the same count again is a duplicate; a smaller count is a
    SITL restart. A jump forward by more than one is new, and the skipped frames are
    counted in :attr:`lost`.
    """

    def __init__(self):
        self.last: int | None = None
        self.lost = 0

    def update(self, frame_count: int) -> str:
        last, self.last = self.last, frame_count
        if last is None:
            return "new"
        if frame_count == last:
            return "duplicate"
        if frame_count < last:
            return "reset"
        self.lost += frame_count - last - 1
        return "new"


# ============================================================================ socket
class JsonSitlEndpoint:
    """UDP endpoint SITL's JSON backend talks to: receive servo packets, reply to the sender.

    Parameters
    ----------
    bind : str
        Local address (default loopback; ``0.0.0.0`` for SITL on another machine).
    port : int
        UDP port (SITL sends to 9002; 0 picks a free one, see :attr:`port`).
    timeout_s : float
        Wall-clock silence after which :meth:`receive` gives up [s].

    lock_peer : bool
        Answer only the first sender of a valid servo packet (:attr:`peer`): packets from
        any other address are ignored and counted in :attr:`foreign_packets` (another
        SITL sending to the same port, e.g. a shared machine's default 9002). A SITL's
        socket keeps its address while it runs; a restarted one at a new address is served
        after the old one's silence ends the run.
    max_first_frame : int, optional
        Adopt as :attr:`peer` only a sender whose packet has at most this ``frame_count``.
        SITL counts the state frames it has received (``frame_counter``, incremented in
        ``SIM_JSON.cpp``'s ``recv_fdm``), so a SITL started for this endpoint begins at 0;
        one already at frame 10 000 is flying with another physics backend and is
        ignored (:attr:`foreign_packets`). None: adopt any.
    impairment : telemetry.mavlink.impairment.LinkImpairment, optional
        Latency, jitter, loss, duplication and reordering of the servo packets received
        (``incoming``) and the state frames sent (``outgoing``), seeded
        (:mod:`telemetry.mavlink.impairment`); :attr:`impairment_counts`.
    answer_duplicates : bool, optional
        Answer a re-sent frame (SITL re-sends after a second without a reply) with the
        reply already sent for it (:attr:`resent_replies`) instead of ignoring it, so that a
        lost reply costs SITL one second instead of stalling the lockstep for good (a
        duplicate is never stepped). Default: on with an impairment, else off (ArduPilot's
        example backends ignore re-sends).

    Attributes
    ----------
    bad_packets : int
        Datagrams ignored because they were no servo packet: wrong magic or length, a
        frame rate or a PWM value ArduPilot never sends (one :class:`SitlPacketWarning`
        for the first).
    foreign_packets : int
        Valid servo packets from another address than :attr:`peer`, ignored (one warning).
    peer : tuple or None
        ``(host, port)`` of the SITL being served (None before its first packet).
    profile : telemetry.step_profile.StepProfile
        Laps ``wait`` (the blocking read of the next packet), ``decode``, ``receive`` (the
        drain) and ``encode`` / ``send`` of each reply.
    """

    def __init__(
        self,
        bind: str = DEFAULT_BIND,
        port: int = DEFAULT_PORT,
        timeout_s: float = 1.0,
        *,
        lock_peer: bool = True,
        max_first_frame: int | None = None,
        impairment=None,
        answer_duplicates: bool | None = None,
    ):
        if not (math.isfinite(timeout_s) and timeout_s > 0):
            raise SitlEndpointError(f"timeout_s = {timeout_s!r}: expected a finite value > 0 s")
        if not (isinstance(port, int) and 0 <= port <= 65535):
            raise SitlEndpointError(f"port = {port!r}: expected an integer in 0..65535")
        self.timeout_s = float(timeout_s)
        self.lock_peer = bool(lock_peer)
        self.max_first_frame = max_first_frame
        self.peer: tuple | None = None
        self.bad_packets = 0
        self.foreign_packets = 0
        self._out = self._in = None
        if impairment is not None and impairment.active:
            self._out, self._in = impairment.queues()
        if answer_duplicates is None:
            answer_duplicates = self._out is not None or self._in is not None
        self.answer_duplicates = bool(answer_duplicates)
        self.resent_replies = 0
        self._ready: list = []  # (data, sender) received and due, not yet read
        self._given: int | None = None  # frame count of the packet last handed out
        self._answer: tuple | None = None  # (frame count, reply, address) last sent
        self.drained = 0
        self.replies = 0
        self.profile = StepProfile()
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind((bind, port))
        except OSError as exc:
            sock.close()
            reason = exc.strerror or str(exc)
            hint = (
                " (another physics backend or `auvsim sitl` already listens there; pick "
                "another port)"
                if exc.errno == errno.EADDRINUSE
                else " (expected an IPv4 address of this machine, e.g. 127.0.0.1 or 0.0.0.0)"
            )
            raise SitlEndpointError(f"cannot listen on UDP {bind}:{port}: {reason}{hint}") from None
        sock.setblocking(False)  # reads are one system call; waits are select()'s
        self.sock = sock
        self.address = sock.getsockname()

    @property
    def port(self) -> int:
        return int(self.address[1])

    def receive(self, timeout_s: float | None = None) -> tuple[ServoPacket, tuple] | None:
        """Next servo packet and its sender, or None after ``timeout_s`` [s] of silence.

        Non-servo datagrams are skipped (they do not restart the timeout).
        """
        timeout = self.timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + timeout
        impaired = self._in is not None or self._out is not None
        while True:
            if not impaired:  # as fast as it goes: one select, one read per packet
                remaining = deadline - time.monotonic()
                if remaining <= 0 or not select.select([self.sock], [], [], remaining)[0]:
                    return None
            datagram = self._poll()
            if datagram is None:
                if impaired:  # wait for the socket or the next delayed unit
                    remaining = deadline - time.monotonic()
                    if remaining <= 0:
                        return None
                    wait = bounded_wait(remaining, self._out, self._in)
                    select.select([self.sock], [], [], wait)
                continue
            self.profile.lap("wait")
            data, sender = datagram
            packet = self._accepted(data, sender, 2)
            if packet is not None:
                self.profile.lap("decode")
                return packet, sender

    def _poll(self) -> tuple[bytes, tuple] | None:
        """The next datagram that has arrived (through the impairment, if any), without
        waiting; the delayed replies that are due go out first."""
        if self._out is not None:
            for data, address in self._out.due():
                self.sock.sendto(data, address)
        while True:
            try:
                datagram = self.sock.recvfrom(65535)
            except (BlockingIOError, ConnectionResetError):  # ICMP error of a reply (Windows)
                break
            if self._in is None:
                return datagram
            self._in.push(datagram)
        if self._in is not None:
            self._ready += self._in.due()
        return self._ready.pop(0) if self._ready else None

    @property
    def impairment_counts(self) -> dict:
        """What the impairment did to each direction (empty without one)."""
        return {name: dict(q.counts) for name, q in (("out", self._out), ("in", self._in))
                if q is not None}  # fmt: skip

    def _accepted(self, data: bytes, sender, stacklevel: int) -> ServoPacket | None:
        """The servo packet in ``data`` if it is one, from the SITL being served; else None,
        counted (:attr:`bad_packets`, :attr:`foreign_packets`; the first of each warns)."""
        try:
            packet = parse_servo_packet(data)
        except ValueError as exc:
            self.bad_packets += 1
            if self.bad_packets == 1:
                warnings.warn(f"ignored a UDP packet from {sender}: {exc}", SitlPacketWarning,
                              stacklevel=stacklevel + 1)  # fmt: skip
            return None
        why = None
        if self.peer is None or not self.lock_peer:
            limit = self.max_first_frame
            if self.peer is None and limit is not None and packet.frame_count > limit:
                why = (f"it is at frame {packet.frame_count} (> {limit}): a SITL flying with "
                       "another physics backend")  # fmt: skip
            else:
                self.peer = sender
        elif sender != self.peer:
            why = f"this run serves the SITL at {self.peer} (another SITL on port {self.port}?)"
        if why is None:
            if self.answer_duplicates and packet.frame_count == self._given:
                answer = self._answer
                if answer is not None and answer[0] == packet.frame_count:  # a re-send
                    self._send(answer[1], answer[2])
                    self.resent_replies += 1
                return None  # the same frame again: never stepped twice
            self._given = packet.frame_count
            return packet
        self.foreign_packets += 1
        if self.foreign_packets == 1:
            warnings.warn(f"ignored a servo packet from {sender}: {why}", SitlPacketWarning,
                          stacklevel=stacklevel + 1)  # fmt: skip
        return None

    def receive_latest(self, timeout_s: float | None = None) -> tuple[ServoPacket, tuple] | None:
        """Like :meth:`receive`, then drain the packets already queued and return the newest
        (stale re-sends after a stall are skipped; :attr:`drained` counts them)."""
        received = self.receive(timeout_s)
        if received is None:
            return None
        while True:
            datagram = self._poll()
            if datagram is None:
                self.profile.lap("receive")
                return received
            packet = self._accepted(*datagram, 2)
            if packet is not None:
                received = (packet, datagram[1])
                self.drained += 1

    def reply(self, data: bytes, address) -> None:
        """Send one state frame to ``address`` (the servo packet's sender)."""
        self.profile.lap("encode")
        self._send(data, address)
        self._answer = (self._given, data, address)
        self.replies += 1
        self.profile.lap("send")

    def _send(self, data: bytes, address) -> None:
        if self._out is None:
            self.sock.sendto(data, address)
            return
        self._out.push((data, address))
        for due, to in self._out.due():
            self.sock.sendto(due, to)

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> JsonSitlEndpoint:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
