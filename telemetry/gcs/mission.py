"""MAVLink mission protocol on the vehicle side: items, checks, upload/download/clear.

Imports nothing from :mod:`auvsim`. Pure parts: :class:`MissionItem` (one item, decoded
from MISSION_ITEM_INT or MISSION_ITEM, encoded back), :func:`waypoint_ned_m` (item ->
NED offset from the origin, depth = negative altitude), :func:`check_mission` (what the
vehicle can fly), :func:`load_plan` / :func:`load_wpl` (QGroundControl ``.plan`` and
``QGC WPL 110`` files). :class:`MissionProtocol` is the state machine of the protocol
(https://mavlink.io/en/services/mission.html), fed messages and a clock; it returns the
replies and owns no socket.

Items flown
-----------
==============================  ===========================================================
``NAV_WAYPOINT`` (16)           fly through (lat, lon, alt); param2 acceptance radius [m]
                                (0: the vehicle's default)
``NAV_LOITER_TIME`` (19)        fly to (lat, lon, alt) and circle it at that depth for
                                param1 [s], radius param3 [m] (0: the vehicle's default;
                                negative: counter-clockwise)
``NAV_RETURN_TO_LAUNCH`` (20)   fly home (the origin) rising to the surface
``DO_CHANGE_SPEED`` (178)       param2 = cruise speed [m/s] (param1 0/1: water speed; -1:
                                no change), from this point on
``DO_JUMP`` (177)               param1 = seq of the item to jump to, param2 = how many
                                times (0..``MAX_JUMP_REPEAT``); then go on past it
==============================  ===========================================================

A position item is in one of the frames
``MAV_FRAME_GLOBAL`` / ``MAV_FRAME_GLOBAL_INT`` (altitude AMSL [m]) or
``MAV_FRAME_GLOBAL_RELATIVE_ALT`` / ``MAV_FRAME_GLOBAL_RELATIVE_ALT_INT`` (altitude
relative to home, which is the NED origin on the sea surface). Altitude is negative below
the surface: depth = -relative altitude = origin altitude - AMSL altitude [m]. Every item,
seq 0 included, is a mission item (PX4's convention: no ArduPilot-style home item);
RTL and the DO_ items take any frame (QGroundControl sends ``MAV_FRAME_MISSION``).
:func:`flight_sequence` unrolls the DO_JUMPs into the order the items are flown.

Refusals (:func:`check_mission`), each with the MAV_MISSION_RESULT a ground station shows:

=================================  =========================================================
more items than ``max_items``      ``MAV_MISSION_NO_SPACE`` (already at MISSION_COUNT)
a command not in the table above   ``MAV_MISSION_UNSUPPORTED`` (named in the STATUSTEXT)
a position item's frame not above  ``MAV_MISSION_UNSUPPORTED_FRAME``
a loiter shorter than 0 s or a     ``MAV_MISSION_INVALID_PARAM1`` / ``..._PARAM3``
radius below ``min_loiter_m``
a speed outside the speed range    ``MAV_MISSION_INVALID_PARAM2``
a jump to itself, out of the       ``MAV_MISSION_INVALID_PARAM1`` / ``..._PARAM2``
mission, or repeat < 0 (forever)
or > ``MAX_JUMP_REPEAT``
latitude/longitude out of range    ``MAV_MISSION_INVALID_PARAM5_X`` / ``..._PARAM6_Y``
point too far from the origin      ``MAV_MISSION_INVALID_PARAM5_X`` (flat-earth map)
above the surface or too deep      ``MAV_MISSION_INVALID_PARAM7``
same point as the previous item    ``MAV_MISSION_INVALID_PARAM5_X`` (closer than
                                   ``min_leg_m``: the leg has no direction)
=================================  =========================================================

A refused upload changes nothing: the previous mission stays. The final MISSION_ACK of an
upload is sent again when its last item comes again (the ground station did not get it).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from telemetry.gcs.identity import statustext
from telemetry.mavlink.geodesy import flat_earth_lat_lon, flat_earth_north_east_m
from telemetry.mavlink.messages import deg_e7

MISSION = mavlink.MAV_MISSION_TYPE_MISSION
AMSL_FRAMES = (mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT)
RELATIVE_FRAMES = (
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
)
WAYPOINT_FRAMES = AMSL_FRAMES + RELATIVE_FRAMES
INT_FRAMES = (mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)

DEFAULT_MAX_ITEMS = 100
#: Commands flown, by name (the STATUSTEXT of a refusal lists them).
FLOWN = {
    mavlink.MAV_CMD_NAV_WAYPOINT: "NAV_WAYPOINT",
    mavlink.MAV_CMD_NAV_LOITER_TIME: "NAV_LOITER_TIME",
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: "NAV_RETURN_TO_LAUNCH",
    mavlink.MAV_CMD_DO_CHANGE_SPEED: "DO_CHANGE_SPEED",
    mavlink.MAV_CMD_DO_JUMP: "DO_JUMP",
}
#: Items with a position (lat, lon, alt).
POSITION_COMMANDS = (mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_TIME)
MAX_JUMP_REPEAT = 100
#: Longest unrolled mission (:func:`flight_sequence`) [items].
MAX_SEQUENCE = 10_000
#: Smallest loiter radius [m]: the INFANTE's turn at 2 m/s needs about that (assumption:
#: the steady turn of the NHSF law at the 45 deg rudder limit is ~10 m, with margin).
DEFAULT_MIN_LOITER_M = 15.0
DEFAULT_MAX_DEPTH_M = 100.0
DEFAULT_MIN_LEG_M = 1.0
#: Farthest waypoint from the origin [m]: the flat-earth map is good to 0.1 m at 1 km and
#: ~10 m at 10 km (:func:`telemetry.mavlink.geodesy.flat_earth_lat_lon`).
DEFAULT_MAX_RANGE_M = 10_000.0
#: Wall-clock time without the next item before the vehicle asks again [s]; after
#: ``UPLOAD_RETRIES`` asks the upload is abandoned and the previous mission kept.
ITEM_TIMEOUT_S = 1.5
UPLOAD_RETRIES = 4


class MissionFileError(ValueError):
    """A mission file cannot be read; names the file and the item."""


# ============================================================================ items
@dataclass(frozen=True)
class MissionItem:
    """One mission item, in plain units.

    Attributes
    ----------
    seq : int
    frame, command : int
        ``MAV_FRAME_*``, ``MAV_CMD_*``.
    lat_deg, lon_deg : float
        WGS84 [deg] (``x``, ``y`` of the message; degE7 in the ``_INT`` forms).
    alt_m : float
        ``z`` [m] in the item's frame (negative = below the surface).
    params : tuple of 4 floats
        param1..param4 (NAV_WAYPOINT: hold [s], acceptance radius [m], pass radius, yaw).
    autocontinue : int
    """

    seq: int
    frame: int
    command: int
    lat_deg: float
    lon_deg: float
    alt_m: float
    params: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    autocontinue: int = 1

    @classmethod
    def from_message(cls, msg) -> MissionItem:
        """From a MISSION_ITEM_INT (x, y in degE7) or MISSION_ITEM (x, y in deg)."""
        scale = 1e-7 if msg.get_type() == "MISSION_ITEM_INT" else 1.0
        return cls(
            seq=int(msg.seq),
            frame=int(msg.frame),
            command=int(msg.command),
            lat_deg=float(msg.x) * scale,
            lon_deg=float(msg.y) * scale,
            alt_m=float(msg.z),
            params=(float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4)),
            autocontinue=int(msg.autocontinue),
        )

    def to_item_int(self, target_system: int, target_component: int, current: int = 0):
        """MISSION_ITEM_INT of this item (frame as stored)."""
        return mavlink.MAVLink_mission_item_int_message(
            target_system, target_component, self.seq, self.frame, self.command, current,
            self.autocontinue, *self.params, deg_e7(self.lat_deg),
            deg_e7(self.lon_deg), self.alt_m, MISSION,
        )  # fmt: skip

    def to_item(self, target_system: int, target_component: int, current: int = 0):
        """MISSION_ITEM (float lat/lon) of this item."""
        return mavlink.MAVLink_mission_item_message(
            target_system, target_component, self.seq, self.frame, self.command, current,
            self.autocontinue, *self.params, self.lat_deg, self.lon_deg, self.alt_m, MISSION,
        )  # fmt: skip


def depth_m(item: MissionItem, origin_alt_m: float = 0.0) -> float:
    """Depth below the surface [m] of a waypoint: ``-alt`` (relative) or ``alt0 - alt``."""
    if item.frame in AMSL_FRAMES:
        return origin_alt_m - item.alt_m
    return -item.alt_m


def waypoint_ned_m(item: MissionItem, origin) -> tuple[float, float, float]:
    """NED position [m] of a waypoint relative to ``origin`` = (lat [deg], lon [deg], alt [m])."""
    lat0, lon0, alt0 = origin
    north, east = flat_earth_north_east_m(item.lat_deg, item.lon_deg, lat0, lon0, alt0)
    return north, east, depth_m(item, alt0)


def item_from_ned_m(seq: int, ned_m, origin, radius_m: float = 0.0) -> MissionItem:
    """A NAV_WAYPOINT (GLOBAL_RELATIVE_ALT_INT) at an NED point [m] (for tests and tools)."""
    lat, lon = flat_earth_lat_lon(ned_m[0], ned_m[1], *origin)
    return MissionItem(
        seq, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_CMD_NAV_WAYPOINT, lat, lon,
        -float(ned_m[2]), (0.0, float(radius_m), 0.0, 0.0),
    )  # fmt: skip


@dataclass(frozen=True)
class MissionCheck:
    """Outcome of :func:`check_mission`: ``result`` (``MAV_MISSION_RESULT``), ``reason``."""

    result: int
    reason: str = ""

    @property
    def accepted(self) -> bool:
        return self.result == mavlink.MAV_MISSION_ACCEPTED


def command_name(command: int) -> str:
    """``NAME (id)`` of a ``MAV_CMD`` (``MAV_CMD_`` dropped)."""
    entry = mavlink.enums["MAV_CMD"].get(command)
    name = entry.name.removeprefix("MAV_CMD_") if entry is not None else "unknown"
    return f"{name} ({command})"


def check_mission(
    items: Sequence[MissionItem],
    origin,
    *,
    max_items: int = DEFAULT_MAX_ITEMS,
    max_depth_m: float = DEFAULT_MAX_DEPTH_M,
    min_leg_m: float = DEFAULT_MIN_LEG_M,
    max_range_m: float = DEFAULT_MAX_RANGE_M,
    speed_range_m_s: tuple[float, float] = (1.0, 3.0),
    min_loiter_m: float = DEFAULT_MIN_LOITER_M,
) -> MissionCheck:
    """Can the vehicle fly ``items``? See the module docstring for every refusal."""
    if len(items) > max_items:
        return MissionCheck(
            mavlink.MAV_MISSION_NO_SPACE, f"{len(items)} items: at most {max_items}"
        )
    previous = None
    for item in items:
        where = f"item {item.seq}"
        if item.command not in FLOWN:
            return MissionCheck(
                mavlink.MAV_MISSION_UNSUPPORTED,
                f"{where}: {command_name(item.command)} unsupported; flown: "
                + ", ".join(FLOWN.values()),
            )
        p1, p2, p3, _ = item.params
        if item.command == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            lo, hi = speed_range_m_s
            if p1 not in (0.0, 1.0) or not (p2 == -1.0 or lo <= p2 <= hi):
                return MissionCheck(
                    mavlink.MAV_MISSION_INVALID_PARAM2,
                    f"{where}: DO_CHANGE_SPEED type {p1:g} speed {p2:g}: expected type 0/1, "
                    f"speed {lo:g}..{hi:g} m/s or -1",
                )
            continue
        if item.command == mavlink.MAV_CMD_DO_JUMP:
            target, repeat = p1, p2
            if not (target == round(target) and 0 <= target < len(items) and target != item.seq):
                return MissionCheck(
                    mavlink.MAV_MISSION_INVALID_PARAM1,
                    f"{where}: DO_JUMP to {target:g}: expected another item 0..{len(items) - 1}",
                )
            if not (repeat == round(repeat) and 0 <= repeat <= MAX_JUMP_REPEAT):
                return MissionCheck(
                    mavlink.MAV_MISSION_INVALID_PARAM2,
                    f"{where}: DO_JUMP repeat {repeat:g}: expected 0..{MAX_JUMP_REPEAT} "
                    "(-1, forever, is not flown)",
                )
            continue
        if item.command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            continue
        if item.command == mavlink.MAV_CMD_NAV_LOITER_TIME:
            if not (math.isfinite(p1) and p1 >= 0):
                return MissionCheck(
                    mavlink.MAV_MISSION_INVALID_PARAM1, f"{where}: loiter time {p1:g} s < 0"
                )
            if not (math.isfinite(p3) and (p3 == 0 or abs(p3) >= min_loiter_m)):
                return MissionCheck(
                    mavlink.MAV_MISSION_INVALID_PARAM3,
                    f"{where}: loiter radius {p3:g} m: expected 0 (default) or at least "
                    f"{min_loiter_m:g} m",
                )
        if item.frame not in WAYPOINT_FRAMES:
            return MissionCheck(
                mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
                f"{where}: frame {item.frame} unsupported, expected one of {WAYPOINT_FRAMES}",
            )
        if not (math.isfinite(item.lat_deg) and -90.0 < item.lat_deg < 90.0):
            return MissionCheck(mavlink.MAV_MISSION_INVALID_PARAM5_X, f"{where}: bad latitude")
        if not (math.isfinite(item.lon_deg) and -180.0 <= item.lon_deg <= 180.0):
            return MissionCheck(mavlink.MAV_MISSION_INVALID_PARAM6_Y, f"{where}: bad longitude")
        north, east, down = waypoint_ned_m(item, origin)
        if math.hypot(north, east) > max_range_m:
            return MissionCheck(
                mavlink.MAV_MISSION_INVALID_PARAM5_X,
                f"{where}: {math.hypot(north, east):.0f} m from home, at most {max_range_m:g} m",
            )
        if not (math.isfinite(down) and 0.0 <= down <= max_depth_m):
            return MissionCheck(
                mavlink.MAV_MISSION_INVALID_PARAM7,
                f"{where}: depth {down:g} m outside 0..{max_depth_m:g} m (altitude = -depth)",
            )
        point = (north, east, down)
        if previous is not None and math.dist(point, previous[1]) < min_leg_m:
            return MissionCheck(
                mavlink.MAV_MISSION_INVALID_PARAM5_X,
                f"{where}: same point as item {previous[0]} (closer than {min_leg_m:g} m)",
            )
        previous = (item.seq, point)
    return MissionCheck(mavlink.MAV_MISSION_ACCEPTED)


def flight_sequence(items: Sequence[MissionItem], first: int = 0, last: int | None = None):
    """Seqs of ``items[first..last]`` in the order they are flown, DO_JUMPs unrolled.

    A DO_JUMP (param1 target, param2 repeat) sends the mission back (or on) to its target
    ``repeat`` times, then is passed; each pass appears in the sequence. A jump whose target
    lies outside ``first..last`` ends the sequence there (nothing outside is flown).

    Raises
    ------
    ValueError
        The unrolled mission would exceed :data:`MAX_SEQUENCE` items.
    """
    last = len(items) - 1 if last is None else last
    jumps_left = {
        k: int(items[k].params[1])
        for k in range(first, last + 1)
        if items[k].command == mavlink.MAV_CMD_DO_JUMP
    }
    out, k = [], first
    while first <= k <= last:
        if len(out) >= MAX_SEQUENCE:
            raise ValueError(f"the unrolled mission exceeds {MAX_SEQUENCE} items")
        out.append(k)
        if k in jumps_left and jumps_left[k] > 0:
            jumps_left[k] -= 1
            k = int(items[k].params[0])
            if not first <= k <= last:
                break
            continue
        k += 1
    return out


# ============================================================================ files
def load_plan(path: str | Path) -> list[MissionItem]:
    """Mission items of a QGroundControl ``.plan`` file (``mission.items``, SimpleItem).

    Raises
    ------
    MissionFileError
        Not JSON, no ``mission.items``, a complex item (survey) or a malformed item.
    """
    path = Path(path)
    try:
        plan = json.loads(path.read_text())
        raw = plan["mission"]["items"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise MissionFileError(f"{path}: not a QGroundControl plan ({exc!r})") from None
    items = []
    for k, entry in enumerate(raw):
        if entry.get("type") != "SimpleItem":
            raise MissionFileError(
                f"{path}: mission.items[{k}] is a {entry.get('type')!r}; only SimpleItem is flown"
            )
        try:
            p = [0.0 if v is None else float(v) for v in entry["params"]]
            items.append(
                MissionItem(len(items), int(entry["frame"]), int(entry["command"]), p[4], p[5],
                            p[6], tuple(p[:4]), int(bool(entry.get("autoContinue", True)))),
            )  # fmt: skip
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise MissionFileError(f"{path}: mission.items[{k}]: {exc!r}") from None
    # QGroundControl writes a DO_JUMP's target as the target's doJumpId; MAVLink wants its seq
    seq_of = {entry.get("doJumpId"): k for k, entry in enumerate(raw)}
    for k, item in enumerate(items):
        if item.command == mavlink.MAV_CMD_DO_JUMP:
            target = seq_of.get(int(item.params[0]))
            if target is None:
                raise MissionFileError(
                    f"{path}: mission.items[{k}]: DO_JUMP to doJumpId {item.params[0]:g}, "
                    "which no item has"
                )
            items[k] = replace(item, params=(float(target), *item.params[1:]))
    return items


def load_wpl(path: str | Path) -> list[MissionItem]:
    """Mission items of a ``QGC WPL 110`` text file (what MAVProxy's ``wp load`` reads)."""
    path = Path(path)
    lines = [ln for ln in path.read_text().splitlines() if ln.strip()]
    if not lines or not lines[0].startswith("QGC WPL 110"):
        raise MissionFileError(f"{path}: first line must be 'QGC WPL 110'")
    items = []
    for n, line in enumerate(lines[1:], start=2):
        f = line.split()
        try:
            items.append(
                MissionItem(int(f[0]), int(f[2]), int(f[3]), float(f[8]), float(f[9]),
                            float(f[10]), tuple(float(v) for v in f[4:8]), int(f[11])),
            )  # fmt: skip
        except (IndexError, ValueError) as exc:
            raise MissionFileError(f"{path}:{n}: expected 12 fields ({exc})") from None
    return items


def wpl_text(items: Sequence[MissionItem]) -> str:
    """``QGC WPL 110`` text of ``items``."""
    rows = ["QGC WPL 110"]
    for item in items:
        p = " ".join(f"{v:.6f}" for v in item.params)
        rows.append(
            f"{item.seq}\t0\t{item.frame}\t{item.command}\t{p}\t{item.lat_deg:.8f}\t"
            f"{item.lon_deg:.8f}\t{item.alt_m:.3f}\t{item.autocontinue}"
        )
    return "\n".join(rows) + "\n"


# ============================================================================ protocol
@dataclass
class _Upload:
    partner: object  # opaque reply address
    system_id: int
    component_id: int
    count: int
    items: list
    last_s: float
    retries: int = 0


class MissionProtocol:
    """Vehicle side of the mission protocol; replies are ``(partner, message)`` pairs.

    Parameters
    ----------
    system_id, component_id : int
        Ours (messages addressed elsewhere are ignored).
    check : callable
        ``check(items) -> MissionCheck`` of a complete upload (e.g. :func:`check_mission`
        with the vehicle's origin and limits).
    on_change : callable, optional
        ``on_change(items)`` after an accepted upload or a clear.
    max_items : int
        Refused at MISSION_COUNT with ``MAV_MISSION_NO_SPACE``.
    item_timeout_s, retries : float, int
        Re-request timing of a stalled upload (wall clock, via ``now_s``).

    Attributes
    ----------
    items : tuple of MissionItem
        The accepted mission.
    current_seq : int
        Current item (MISSION_SET_CURRENT, or the vehicle as it flies).
    """

    def __init__(
        self,
        system_id: int = 1,
        component_id: int = 1,
        *,
        check: Callable[[Sequence[MissionItem]], MissionCheck],
        on_change: Callable[[tuple], object] | None = None,
        on_set_current: Callable[[int], object] | None = None,
        max_items: int = DEFAULT_MAX_ITEMS,
        item_timeout_s: float = ITEM_TIMEOUT_S,
        retries: int = UPLOAD_RETRIES,
    ):
        self.system_id, self.component_id = system_id, component_id
        self.check = check
        self.on_change = on_change
        self.on_set_current = on_set_current
        self.max_items = int(max_items)
        self.item_timeout_s = float(item_timeout_s)
        self.retries = int(retries)
        self.items: tuple[MissionItem, ...] = ()
        self.current_seq = 0
        self.upload: _Upload | None = None
        #: (partner ids, item count, MAV_MISSION_RESULT) of the last upload completed: its
        #: ACK is sent again if its last item comes again (the ACK was lost on the way).
        self._done: tuple | None = None
        self.uploads_abandoned = 0
        self.last_result: MissionCheck | None = None

    # ------------------------------------------------------------------ helpers
    def _for_us(self, msg) -> bool:
        return getattr(msg, "target_system", 0) in (0, self.system_id) and getattr(
            msg, "target_component", 0
        ) in (0, self.component_id, mavlink.MAV_COMP_ID_ALL)

    @staticmethod
    def _ack(msg_or_ids, result: int, mission_type: int = MISSION):
        sysid, compid = msg_or_ids
        return mavlink.MAVLink_mission_ack_message(sysid, compid, result, mission_type)

    def _request(self, up: _Upload):
        return mavlink.MAVLink_mission_request_int_message(
            up.system_id, up.component_id, len(up.items), MISSION
        )

    # ------------------------------------------------------------------ entry points
    def handle(self, msg, partner, now_s: float) -> list:
        """Replies to one received message (``[]`` if it is not a mission message for us)."""
        kind = msg.get_type()
        if not kind.startswith("MISSION_") or not self._for_us(msg):
            return []
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = getattr(msg, "mission_type", MISSION)
        if kind == "MISSION_COUNT":
            if mtype != MISSION:
                return [(partner, self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, mtype))]
            return self._start_upload(msg, src, partner, now_s)
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            return self._item(msg, src, partner, now_s) if mtype == MISSION else []
        if kind == "MISSION_REQUEST_LIST":
            count = len(self.items) if mtype == MISSION else 0
            return [(partner, mavlink.MAVLink_mission_count_message(*src, count, mtype))]
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            if mtype != MISSION or not 0 <= msg.seq < len(self.items):
                return [(partner, self._ack(src, mavlink.MAV_MISSION_INVALID_SEQUENCE, mtype))]
            item, current = self.items[msg.seq], int(msg.seq == self.current_seq)
            encode = item.to_item_int if kind == "MISSION_REQUEST_INT" else item.to_item
            return [(partner, encode(*src, current))]
        if kind == "MISSION_CLEAR_ALL":
            if mtype != MISSION:
                return [(partner, self._ack(src, mavlink.MAV_MISSION_UNSUPPORTED, mtype))]
            self.set_items(())
            return [(partner, self._ack(src, mavlink.MAV_MISSION_ACCEPTED))]
        if kind == "MISSION_SET_CURRENT":
            if 0 <= msg.seq < len(self.items):
                self.current_seq = int(msg.seq)
                if self.on_set_current is not None:
                    self.on_set_current(self.current_seq)
            return []  # the vehicle's next MISSION_CURRENT answers
        return []  # MISSION_ACK of a download, MISSION_CURRENT, ...

    def tick(self, now_s: float) -> list:
        """Re-request a stalled upload item; abandon it after the retries (state kept)."""
        up = self.upload
        if up is None or now_s - up.last_s < self.item_timeout_s:
            return []
        if up.retries >= self.retries:
            self.upload = None
            self.uploads_abandoned += 1
            ack = self._ack(
                (up.system_id, up.component_id), mavlink.MAV_MISSION_OPERATION_CANCELLED
            )
            text = f"mission upload abandoned at item {len(up.items)} of {up.count}; kept old"
            return [(up.partner, ack), (up.partner, statustext(text))]
        up.retries += 1
        up.last_s = now_s
        return [(up.partner, self._request(up))]

    # ------------------------------------------------------------------ upload
    def _start_upload(self, msg, src, partner, now_s) -> list:
        up = self.upload
        if up is not None and src != (up.system_id, up.component_id):
            return [(partner, self._ack(src, mavlink.MAV_MISSION_DENIED))]  # busy with another
        self.upload = None  # a new MISSION_COUNT from the same partner restarts
        if msg.count > self.max_items:
            self.last_result = MissionCheck(
                mavlink.MAV_MISSION_NO_SPACE, f"{msg.count} items: at most {self.max_items}"
            )
            return [
                (partner, self._ack(src, mavlink.MAV_MISSION_NO_SPACE)),
                (partner, statustext(f"mission refused: {self.last_result.reason}")),
            ]
        if msg.count == 0:
            self.set_items(())
            return [(partner, self._ack(src, mavlink.MAV_MISSION_ACCEPTED))]
        self.upload = _Upload(partner, *src, int(msg.count), [], now_s)
        return [(partner, self._request(self.upload))]

    def _item(self, msg, src, partner, now_s) -> list:
        up = self.upload
        if up is None:
            done = self._done  # the last item again: its ACK was lost, send it again
            if done is not None and done[:2] == (src, msg.seq + 1):
                return [(partner, self._ack(src, done[2]))]
            return []
        if src != (up.system_id, up.component_id):
            return []
        up.partner, up.last_s, up.retries = partner, now_s, 0
        if msg.seq != len(up.items):
            return [(partner, self._request(up))]  # duplicate or out of order: ask again
        up.items.append(MissionItem.from_message(msg))
        if len(up.items) < up.count:
            return [(partner, self._request(up))]
        self.upload = None
        result = self.check(up.items)
        self.last_result = result
        self._done = (src, up.count, result.result)
        replies = [(partner, self._ack(src, result.result))]
        if result.accepted:
            self.set_items(tuple(up.items))
        else:
            replies.append((partner, statustext(f"mission refused: {result.reason}")))
        return replies

    def set_items(self, items) -> None:
        """Make ``items`` the mission (renumbered from 0), as an accepted upload does."""
        self.items = tuple(replace(item, seq=k) for k, item in enumerate(items))
        self.current_seq = 0
        if self.on_change is not None:
            self.on_change(self.items)


class MissionState:
    """``MISSION_CURRENT.mission_state`` values, by name."""

    NO_MISSION = mavlink.MISSION_STATE_NO_MISSION
    NOT_STARTED = mavlink.MISSION_STATE_NOT_STARTED
    ACTIVE = mavlink.MISSION_STATE_ACTIVE
    PAUSED = mavlink.MISSION_STATE_PAUSED
    COMPLETE = mavlink.MISSION_STATE_COMPLETE


def invalid_mission(reason: str) -> MissionCheck:
    """A mission refused as a whole (``MAV_MISSION_INVALID``)."""
    return MissionCheck(mavlink.MAV_MISSION_INVALID, reason)


def item_reached(seq: int):
    """MISSION_ITEM_REACHED of item ``seq``."""
    return mavlink.MAVLink_mission_item_reached_message(seq)
