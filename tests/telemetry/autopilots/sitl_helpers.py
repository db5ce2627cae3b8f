"""Start the real autopilot SITL binaries against auvsim and talk to them as a ground station.

One boot helper per autopilot (:func:`boot_px4`, :func:`boot_ardusub`) on one shared boot
sequence; the fixtures of ``conftest.py`` bind them to the builds that AUVSIM_PX4_SITL /
AUVSIM_ARDUSUB_SITL point at (the tests skip without them). Used by
``tests/telemetry/autopilots/test_*_sitl.py`` and by the measurements in the notes. Every
process started here is ended by its own handle.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pymavlink import mavutil

from telemetry.mavlink.geodesy import DEFAULT_ORIGIN, flat_earth_north_east_m
from telemetry.mavlink.messages import ned_velocity_m_s
from telemetry.record import RunRecord

REPO = Path(__file__).resolve().parents[3]
#: Autopilot attitude against auvsim's truth, RMS per axis [deg]
RMS_LIMIT_DEG = 2.0
#: The shipped mission (telemetry/autopilots/ardusub/infante_mission.waypoints), NED [m].
MISSION_NED_M = ((60.0, 0.0, 6.0), (60.0, 60.0, 8.0), (0.0, 60.0, 6.0))


class Process:
    """A child process with its output in a file; ended (by its pid) on :meth:`stop`."""

    def __init__(self, argv, cwd, log_path, env=None):
        self.log_path = Path(log_path)
        self._log = open(self.log_path, "wb")  # noqa: SIM115 (closed in stop)
        self.proc = subprocess.Popen(
            argv,
            cwd=cwd,
            env=env,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
        )

    @property
    def pid(self) -> int:
        return self.proc.pid

    def wait(self, timeout_s: float) -> int | None:
        try:
            return self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            return None

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            if self.wait(5.0) is None:
                self.proc.kill()
                self.proc.wait(5.0)
        self._log.close()

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")


def auvsim(args, cwd, log_path) -> Process:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return Process([sys.executable, "-m", "auvsim", *args], cwd, log_path, env)


def start_px4(px4_dir, scratch: Path, autostart: int | None = None) -> Process:
    """PX4 SITL with the shipped INFANTE airframe ``autostart`` (default 22001), from a
    scratch copy in ``scratch``."""
    from telemetry.autopilots import PX4_AUTOSTART, px4_launch

    argv, work, env = px4_launch(px4_dir, scratch, autostart or PX4_AUTOSTART)
    return Process(argv, work, scratch / "px4.log", env)


def start_ardusub(ardusub_dir, scratch: Path, speedup: float = 1.0, params=()) -> Process:
    """ArduSub SITL (JSON backend to 127.0.0.1:9002) with ArduPilot's sub.parm, the shipped
    infante.parm and then the parameter files ``params``, writing its eeprom and logs in
    ``scratch``."""
    import shutil

    from telemetry.autopilots import ARDUSUB_PARAMS

    ardusub_dir = Path(ardusub_dir)
    shutil.copy(ardusub_dir / "sub.parm", scratch / "sub.parm")
    names = ["sub.parm"]
    for path in (ARDUSUB_PARAMS, *params):
        shutil.copy(path, scratch / Path(path).name)
        names.append(Path(path).name)
    argv = [str(ardusub_dir / "ardusub"), "--model", "JSON:127.0.0.1", "--speedup", str(speedup)]
    argv += ["--defaults", ",".join(names), "-I0", "-w", "--home", "38.6916,-9.2160,0,0"]
    return Process(argv, scratch, scratch / "ardusub.log")


class GroundStation(threading.Thread):
    """A MAVLink ground station on a pymavlink connection, recording what it hears.

    Attributes
    ----------
    attitude : list of (time_boot_ms, roll, pitch, yaw)
    heartbeats : list of (wall time, base_mode, custom_mode)
    texts : list of STATUSTEXT strings
    """

    def __init__(self, url: str, source_system: int = 255):
        super().__init__(daemon=True)
        self.conn = mavutil.mavlink_connection(url, source_system=source_system, dialect="common")
        self.attitude: list[tuple[int, float, float, float]] = []
        #: GLOBAL_POSITION_INT: (time_boot_ms, lat [degE7], lon [degE7], vx, vy [cm/s])
        self.positions: list[tuple[int, int, int, int, int]] = []
        #: GLOBAL_POSITION_INT: (time_boot_ms, relative_alt [mm], vz [cm/s])
        self.altitudes: list[tuple[int, int, int]] = []
        self.heartbeats: list[tuple[float, int, int]] = []
        self.texts: list[str] = []
        self.acks: list[tuple[int, int]] = []
        #: MISSION_ITEM_REACHED: (time_boot_ms of the latest ATTITUDE, seq)
        self.reached: list[tuple[int, int]] = []
        self.mission_requests: list[int] = []
        self.mission_acks: list[int] = []
        self.stop_event = threading.Event()
        self.manual: tuple[int, int, int, int] | None = None
        self.rc_override: list[int] | None = None
        #: (type_mask, x, y, z [m, NED], yaw [rad]) streamed as SET_POSITION_TARGET_LOCAL_NED
        self.position_target: tuple[int, float, float, float, float] | None = None
        #: PARAM_VALUE by name, as the autopilot reported it
        self.params: dict[str, float] = {}
        self.lock = threading.Lock()
        self.last_message = {}
        #: (name, Process) that must run while :meth:`wait_for` waits
        self.watched: list[tuple[str, Process]] = []

    def watch(self, name: str, process: Process) -> None:
        """Make :meth:`wait_for` fail at once, with ``process``'s last output, when it ends."""
        self.watched.append((name, process))

    def run(self):
        next_stick = next_heartbeat = time.monotonic()
        while not self.stop_event.is_set():
            msg = self.conn.recv_match(blocking=True, timeout=0.01)
            now = time.monotonic()
            if msg is not None:
                self._handle(msg, now)
            if now >= next_heartbeat:  # a ground station says it is there (GCS failsafe)
                next_heartbeat = now + 1.0
                self.conn.mav.heartbeat_send(
                    mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0
                )
            if now >= next_stick:
                next_stick = now + 0.02  # 50 Hz of wall time
                with self.lock:
                    manual, override = self.manual, self.rc_override
                    target = self.position_target
                if target is not None and self.conn.target_system:
                    mask, x, y, z, yaw = target
                    self.conn.mav.set_position_target_local_ned_send(
                        0, self.conn.target_system, self.conn.target_component,
                        mavutil.mavlink.MAV_FRAME_LOCAL_NED, mask, x, y, z,
                        0, 0, 0, 0, 0, 0, yaw, 0,
                    )  # fmt: skip
                if manual is not None and self.conn.target_system:
                    self.conn.mav.manual_control_send(self.conn.target_system, *manual, 0)
                if override is not None and self.conn.target_system:
                    self.conn.mav.rc_channels_override_send(
                        self.conn.target_system, self.conn.target_component, *override
                    )

    def _handle(self, msg, now):
        kind = msg.get_type()
        self.last_message[kind] = msg
        if kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
            if not self.conn.target_system:
                self.conn.target_system = msg.get_srcSystem()
                self.conn.target_component = msg.get_srcComponent()
            self.heartbeats.append((now, msg.base_mode, msg.custom_mode))
        elif kind == "ATTITUDE":
            self.attitude.append((msg.time_boot_ms, msg.roll, msg.pitch, msg.yaw))
        elif kind == "GLOBAL_POSITION_INT":
            self.positions.append((msg.time_boot_ms, msg.lat, msg.lon, msg.vx, msg.vy))
            self.altitudes.append((msg.time_boot_ms, msg.relative_alt, msg.vz))
        elif kind == "STATUSTEXT":
            self.texts.append(msg.text)
        elif kind == "COMMAND_ACK":
            self.acks.append((msg.command, msg.result))
        elif kind == "MISSION_ITEM_REACHED":
            self.reached.append((self.attitude[-1][0] if self.attitude else 0, msg.seq))
        elif kind == "PARAM_VALUE":
            self.params[msg.param_id] = msg.param_value
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            self.mission_requests.append(msg.seq)
        elif kind == "MISSION_ACK":
            self.mission_acks.append(msg.type)

    def wait_for(self, predicate, timeout_s: float, what: str):
        """Wait until ``predicate()`` (checked every 50 ms); fail after ``timeout_s`` [s], or
        as soon as a :meth:`watch`-ed process has ended (the run cannot get there)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate():
                return
            for name, process in self.watched:
                code = process.proc.poll()
                if code is not None:
                    tail = process.output()[-2000:]
                    raise RuntimeError(
                        f"waiting for {what}: {name} ended (exit {code}); its output ends:\n{tail}"
                    )
            time.sleep(0.05)
        raise TimeoutError(f"{what} not within {timeout_s} s; autopilot said: {self.texts[-15:]}")

    def command(self, command, *params):
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(
            self.conn.target_system, self.conn.target_component, command, 0, *p
        )

    def command_until_accepted(self, command, *params, timeout_s=30.0, what="command"):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            n = len(self.acks)
            self.command(command, *params)
            t = time.monotonic() + 1.0
            while time.monotonic() < t:
                for c, r in self.acks[n:]:
                    if c == command and r == mavutil.mavlink.MAV_RESULT_ACCEPTED:
                        return
                time.sleep(0.02)
        raise TimeoutError(f"{what} not accepted within {timeout_s} s: {self.texts[-15:]}")

    def upload_mission(self, items, timeout_s: float = 30.0) -> int:
        """Upload ``items`` (:class:`telemetry.gcs.mission.MissionItem`, numbered as the
        autopilot does: ArduPilot's item 0 is home, PX4's the first waypoint) as
        MISSION_ITEM_INT; returns MAV_MISSION_ACCEPTED, raises on a refusal or when the
        upload does not finish within ``timeout_s``."""
        n_acks = len(self.mission_acks)
        self.mission_requests.clear()
        mav, target = self.conn.mav, (self.conn.target_system, self.conn.target_component)
        mav.mission_count_send(*target, len(items), 0)
        deadline = time.monotonic() + timeout_s
        sent = 0
        while len(self.mission_acks) == n_acks:
            if time.monotonic() > deadline:
                raise TimeoutError(f"mission upload: {sent} items answered, {self.texts[-5:]}")
            for seq in list(self.mission_requests):
                mav.send(items[seq].to_item_int(*target))
                sent = max(sent, seq + 1)
            self.mission_requests.clear()
            time.sleep(0.05)
        result = self.mission_acks[-1]
        if result != mavutil.mavlink.MAV_MISSION_ACCEPTED:
            raise RuntimeError(f"mission refused: MAV_MISSION_RESULT {result}, {self.texts[-5:]}")
        return result

    def set_param(self, name: str, value: float, timeout_s: float = 10.0):
        """PARAM_SET ``name`` (REAL32 or INT32 by Python type) until the autopilot reports it."""
        kind = mavutil.mavlink.MAV_PARAM_TYPE_INT32 if isinstance(value, int) else None
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if kind is None:
                self.conn.mav.param_set_send(
                    self.conn.target_system, self.conn.target_component, name.encode(),
                    float(value), mavutil.mavlink.MAV_PARAM_TYPE_REAL32,
                )  # fmt: skip
            else:  # PX4 sends INT32 parameters as their bytes in the float field
                import struct

                raw = struct.unpack("<f", struct.pack("<i", value))[0]
                self.conn.mav.param_set_send(
                    self.conn.target_system, self.conn.target_component, name.encode(), raw, kind
                )
            t = time.monotonic() + 1.0
            while time.monotonic() < t:
                got = self.params.get(name)
                if got is not None and (kind is not None or abs(got - value) < 1e-6):
                    return
                time.sleep(0.02)
        raise TimeoutError(f"parameter {name} not set within {timeout_s} s: {self.texts[-15:]}")

    def set_interval(self, message_id: int, rate_hz: float):
        self.command(mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, message_id, 1e6 / rate_hz)

    def stream_attitude(self, rate_hz: float, what: str):
        """Ask for ATTITUDE at ``rate_hz``; wait (40 s) until more than 10 have come."""
        self.set_interval(mavutil.mavlink.MAVLINK_MSG_ID_ATTITUDE, rate_hz)
        self.wait_for(lambda: len(self.attitude) > 10, 40, what)

    @property
    def armed(self) -> bool:
        return bool(
            self.heartbeats and self.heartbeats[-1][1] & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        )

    def close(self):
        self.stop_event.set()
        self.join(2.0)
        self.conn.close()


@dataclass
class Session:
    """What a boot helper started: auvsim, the autopilot's SITL and the ground station."""

    sim: Process
    autopilot: Process
    gcs: GroundStation
    #: where auvsim saves its record
    record_path: Path

    def finished(self, timeout_s: float) -> RunRecord:
        """auvsim's record, once it has ended (within ``timeout_s`` [s]) with exit status 0."""
        assert self.sim.wait(timeout_s) == 0, self.sim.output()
        return RunRecord.load(self.record_path)


@contextmanager
def _boot(name, sim_args, scratch: Path, start_autopilot, gcs_url: str, gcs_after_s: float,
          record_path: Path):  # fmt: skip
    """The boot sequence of both autopilots: ``auvsim *sim_args`` in ``scratch``, 1 s later
    ``start_autopilot()`` (a :class:`Process`), ``gcs_after_s`` [s] later a ground station on
    ``gcs_url`` that watches both and has heard the autopilot's heartbeat (within 40 s).
    Yields a :class:`Session`; every process is ended on exit."""
    sim = auvsim(sim_args, scratch, scratch / "auvsim.log")
    autopilot = gcs = None
    try:
        time.sleep(1.0)
        autopilot = start_autopilot()
        if gcs_after_s:
            time.sleep(gcs_after_s)
        gcs = GroundStation(gcs_url)
        gcs.watch("auvsim", sim)
        gcs.watch(f"{name} SITL", autopilot)
        gcs.start()
        gcs.wait_for(lambda: gcs.conn.target_system, 40, f"{name} heartbeat")
        yield Session(sim, autopilot, gcs, record_path)
    finally:
        if gcs is not None:
            gcs.close()
        if autopilot is not None:
            autopilot.stop()
        sim.stop()


@contextmanager
def boot_px4(
    px4_dir, scratch: Path, hil_args, *, attitude_hz: float = 20.0, params=None,
    scenario: str = "px4_infante", autostart: int | None = None,
):  # fmt: skip
    """``auvsim hil scenario *hil_args`` (record ``scratch/hil.npz``, 30 s for PX4 to
    connect) and PX4 SITL (airframe ``autostart``, default 22001) from a scratch copy in
    ``scratch``, a ground station on UDP 14550 that heard its heartbeat and receives
    ATTITUDE at ``attitude_hz``; then ``params`` ({name: value}) set over MAVLink. Yields a
    :class:`Session`; every process is ended on exit."""
    sim_args = ["hil", str(scenario), *hil_args, "--out", str(scratch), "--connect-timeout", "30"]
    px4 = _boot("PX4", sim_args, scratch, lambda: start_px4(px4_dir, scratch, autostart),
                "udpin:127.0.0.1:14550", 0.0, scratch / "hil.npz")  # fmt: skip
    with px4 as run:
        run.gcs.stream_attitude(attitude_hz, "PX4 attitude")
        for name, value in (params or {}).items():
            run.gcs.set_param(name, value)
        yield run


@contextmanager
def boot_ardusub(
    ardusub_dir, scratch: Path, scenario: str, sitl_args=(), *, speedup: float = 4.0,
    mode: int | None = 0, attitude_hz: float = 20.0, arm_timeout_s: float = 60.0, params=(),
):  # fmt: skip
    """``auvsim sitl scenario *sitl_args`` (record ``scratch/sitl.npz``, ends 6 s after SITL
    falls silent) and ArduSub SITL in ``scratch``, a ground station on TCP 5760 that heard its
    heartbeat; with ``mode`` (ArduSub mode number, 0 STABILIZE) it also receives ATTITUDE at
    ``attitude_hz``, centres the sticks (RC override 1500), sets the mode and arms;
    ``params``: parameter files loaded after infante.parm. Yields a :class:`Session`; every
    process is ended on exit."""
    sim_args = ["sitl", scenario, *sitl_args, "--out", str(scratch), "--timeout", "6"]
    sub = _boot("ArduSub", sim_args, scratch,
                lambda: start_ardusub(ardusub_dir, scratch, speedup, params),
                "tcp:127.0.0.1:5760", 1.0, scratch / "sitl.npz")  # fmt: skip
    with sub as run:
        gcs = run.gcs
        if mode is not None:
            gcs.stream_attitude(attitude_hz, "ArduSub attitude")
            with gcs.lock:
                gcs.rc_override = [1500] * 8
            gcs.command_until_accepted(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, mode, what="mode")
            gcs.command_until_accepted(
                mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout_s=arm_timeout_s,
                what="arm",
            )  # fmt: skip
        yield run


def ardusub_mission_items(waypoints_ned_m):
    """ArduSub's mission of ``waypoints_ned_m`` (NED [m] from the default origin): item 0
    home (ArduPilot overwrites it), then one fast waypoint (no hold) per point, its depth
    relative to home (:func:`telemetry.gcs.mission.item_from_ned_m`)."""
    from telemetry.gcs.mission import MissionItem, item_from_ned_m

    mav = mavutil.mavlink
    home = MissionItem(0, mav.MAV_FRAME_GLOBAL, mav.MAV_CMD_NAV_WAYPOINT, *DEFAULT_ORIGIN[:2],
                       0.0, (0.0, 0.0, 0.0, 0.0))  # fmt: skip
    return [home] + [item_from_ned_m(i + 1, wp, DEFAULT_ORIGIN)
                     for i, wp in enumerate(waypoints_ned_m)]  # fmt: skip


def start_mission(gcs, items) -> float:
    """Upload ``items`` to ArduSub, wait for EKF3 to use the (USBL) GPS, set AUTO (mode 3);
    returns the sim time of AUTO [s] (GLOBAL_POSITION_INT at 10 Hz from now)."""
    mav = mavutil.mavlink
    gcs.set_interval(mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 10)
    gcs.upload_mission(items)
    gcs.wait_for(lambda: any("is using GPS" in x for x in gcs.texts), 120, "EKF3 GPS")
    gcs.command_until_accepted(mav.MAV_CMD_DO_SET_MODE, 1, 3, what="AUTO")
    return gcs.attitude[-1][0] / 1000.0


def start_shipped_mission(gcs) -> float:
    """:func:`start_mission` with the shipped mission file (``ARDUSUB_MISSION``)."""
    from telemetry.autopilots import ARDUSUB_MISSION
    from telemetry.gcs.mission import load_wpl

    return start_mission(gcs, load_wpl(ARDUSUB_MISSION))


def mission_flight(name, record, gcs, t_from_s, *, time_offset_s=0.0, seq_offset=1,
                   waypoints_ned_m=None):  # fmt: skip
    """An autopilot's flight as ``auvsim missions`` reads it
    (:class:`auvsim.experiments.missions.MissionFlight`), from ``t_from_s`` [sim s] (the
    mission start) on: auvsim's truth, the first MISSION_ITEM_REACHED of each item (item
    ``seq`` is waypoint ``seq - seq_offset``: 1 for ArduPilot, whose item 0 is home; 0 for
    PX4) and the autopilot's GLOBAL_POSITION_INT in the origin's NED. ``time_offset_s``:
    the autopilot's ``time_boot_ms`` / 1000 minus sim time (0 for ArduSub, whose clock is
    auvsim's)."""
    from auvsim.experiments import missions

    def sim_s(ms):
        return ms / 1000.0 - time_offset_s

    positions = [row for row in gcs.positions if sim_s(row[0]) >= t_from_s]
    ne = [flat_earth_north_east_m(lat / 1e7, lon / 1e7, *DEFAULT_ORIGIN[:2])
          for _, lat, lon, *_ in positions]  # fmt: skip
    t_alt = np.array([sim_s(row[0]) for row in gcs.altitudes])
    t_pos = np.array([sim_s(row[0]) for row in positions])
    estimate = {
        "t_s": t_pos,
        "north_m": np.array([n for n, _ in ne]),
        "east_m": np.array([e for _, e in ne]),
        "down_m": np.interp(t_pos, t_alt, [-row[1] / 1000.0 for row in gcs.altitudes]),
    }
    first: dict[int, float] = {}
    for ms, seq in gcs.reached:
        first.setdefault(seq - seq_offset, sim_s(ms))
    reached = [(i, t) for i, t in first.items() if i >= 0]
    return missions.flight_from_record(
        name, record, reached, estimate, t_from_s, waypoints_ned_m
    )  # fmt: skip


def save_mission_flight(flight, record, path: Path) -> Path:
    """Write ``flight`` (and its record beside it) to ``path``
    (:func:`auvsim.experiments.missions.save_flight`), and copy both to
    ``$AUVSIM_FLIGHTS_DIR`` when that is set (``auvsim missions`` then reads them there)."""
    import shutil

    from auvsim.experiments import missions

    path = missions.save_flight(flight, record, path)
    if out := os.environ.get("AUVSIM_FLIGHTS_DIR"):
        Path(out).mkdir(parents=True, exist_ok=True)
        for f in (path, path.with_suffix(".npz")):
            shutil.copy(f, Path(out) / f.name)
    return path


def pause(process: Process, gcs, after_s: float, for_s: float) -> int:
    """Wait ``after_s``, then SIGSTOP our own child ``process`` for ``for_s`` [s] and resume
    it; returns the autopilot's last ATTITUDE time [ms] before the pause."""
    time.sleep(after_s)
    stop_ms = gcs.attitude[-1][0]
    os.kill(process.pid, signal.SIGSTOP)  # our own child, by its pid
    time.sleep(for_s)
    os.kill(process.pid, signal.SIGCONT)
    return stop_ms


def attitude_error_rms_deg(attitude, record, time_offset_s: float, t_from_s: float):
    """RMS of autopilot minus truth [deg] for roll, pitch, yaw, at the autopilot's samples
    with sim time >= ``t_from_s`` (``time_boot_ms`` = (sim time + offset) * 1000)."""
    errs = attitude_errors_deg(attitude, record, time_offset_s, t_from_s)
    return np.sqrt(np.mean(errs**2, axis=0)), len(errs)


def attitude_errors_deg(attitude, record, time_offset_s: float, t_from_s: float):
    """Autopilot minus truth [deg], one row (roll, pitch, yaw) per autopilot sample."""
    t = record["t_s"]
    errs = []
    for ms, roll, pitch, yaw in attitude:
        ts = ms / 1000.0 - time_offset_s
        if ts < t_from_s or ts > t[-1]:
            continue
        truth = [np.interp(ts, t, record[k]) for k in ("roll_rad", "pitch_rad")]
        yaw_t = np.interp(ts, t, np.unwrap(record["yaw_rad"]))
        d = [roll - truth[0], pitch - truth[1], yaw - yaw_t]
        errs.append([math.degrees((x + math.pi) % (2 * math.pi) - math.pi) for x in d])
    return np.array(errs).reshape(-1, 3)


def write_summary(scratch: Path, name, record, rms, n, errors=None, **extra):
    """What an attitude test measured, as ``scratch/summary.json`` beside its record (quoted
    in the notes)."""
    keep = ("replies", "silent_steps", "startup_steps", "started_at_s", "gps_messages", "steps")
    keep += ("frames", "duplicates", "drained", "lost_frames", "frame_rate_hz", "surface_breaches")
    keep += ("lockstep_sim_s", "lockstep_wall_s")
    meta = {k: record.metadata[k] for k in keep if k in record.metadata}
    text = {"test": name, "rms_roll_pitch_yaw_deg": [float(x) for x in rms], "samples": n}
    if errors is not None and len(errors):
        text["mean_roll_pitch_yaw_deg"] = [float(x) for x in errors.mean(axis=0)]
    (scratch / "summary.json").write_text(json.dumps({**text, **meta, **extra}, indent=1))


def navigation_errors(gcs, record, time_offset_s, t_from_s):
    """Autopilot estimate minus truth at the autopilot's GLOBAL_POSITION_INT samples after
    ``t_from_s``: rows (sim time, north error [m], east error [m], v_north error, v_east
    error [m/s])."""
    t = record["t_s"]
    rows = []
    for ms, lat, lon, vx, vy in gcs.positions:
        ts = ms / 1000.0 - time_offset_s
        if ts < t_from_s or ts > t[-1]:
            continue
        north, east = flat_earth_north_east_m(lat * 1e-7, lon * 1e-7, *DEFAULT_ORIGIN)
        truth = {k: float(np.interp(ts, t, record[k])) for k in record.channels if k != "t_s"}
        v = ned_velocity_m_s(truth)
        rows.append(
            (ts, north - truth["north_m"], east - truth["east_m"], vx / 100 - v[0], vy / 100 - v[1])
        )
    return np.array(rows).reshape(-1, 5)


def write_navigation_summary(scratch: Path, name, errors, record, **extra):
    """The RMS of :func:`navigation_errors` (north, east [m], v_north, v_east [m/s]), also
    written as ``scratch/summary.json``."""
    meta = {k: record.metadata.get(k) for k in ("navigation", "odometry_messages", "usbl_messages")}
    rms = np.sqrt(np.mean(errors[:, 1:] ** 2, axis=0)) if len(errors) else [math.nan] * 4
    text = {"test": name, "samples": len(errors)}
    text["rms_north_east_m_vn_ve_m_s"] = [float(x) for x in rms]
    (scratch / "summary.json").write_text(json.dumps({**text, **meta, **extra}, indent=1))
    return rms
