"""The simulated INFANTE as a MAVLink vehicle: it flies its own NHSF autopilot with
Serret–Frenet guidance, one control step at a time, commanded by ground stations.

:class:`SimulatedVehicle` is the closed loop of :func:`auvsim.runs.loop.run_closed_loop`
cut into steps, plus the vehicle logic MAVLink needs: arming, modes
(:mod:`telemetry.gcs.identity`), setpoints, a mission turned into a
:class:`controllers.waypoint_path.WaypointPath`, and parameters that re-synthesise the laws.
:func:`run_vehicle` paces it against the wall clock (``speed_factor`` times real time) and
serves a :class:`telemetry.gcs.vehicle_endpoint.VehicleEndpoint` every control step, until
stopped; the record is saved whatever ends it (:class:`auvsim.runs.record.RecordKeeper`).

Per control step (``sim.control_period_s``), armed:

* HOLD / HEADING_DEPTH: psi_d = the heading setpoint, z_d = the depth setpoint; SURFACE:
  the same with z_d = 0;
* HEADING_DEPTH flying the scenario's task (:meth:`SimulatedVehicle.fly_task`): psi_d
  (and z_d for a 3-D path) from the scenario's guidance, a
  :class:`auvsim.runs.tasks.YawSchedule` or :class:`auvsim.runs.tasks.PathGuidance`,
  until it finishes (then HOLD) or a ground station sends a heading, depth, mode or mission
  command;
* MISSION: the items in the order flown (:func:`telemetry.gcs.mission.flight_sequence`,
  DO_JUMPs unrolled). Each leg -- the position items up to the next loiter or RTL -- is a
  path from where the vehicle is when the leg starts (tangent = its heading) through its
  points; psi_d, z_d from the guidance (eqs. 26-27, look-ahead ``GUID_XI_M``) along it.
  A position item counts as reached -- MISSION_ITEM_REACHED(seq), then the next item is
  current -- when the vehicle comes within its acceptance radius (item param2, default
  ``WP_RADIUS_M``) or the virtual target passes it; a DO_CHANGE_SPEED or DO_JUMP when its
  turn comes; a NAV_LOITER_TIME after circling its point for param1 s; an RTL (home at the
  surface) ends the mission. After the last one the vehicle goes to HOLD on the final
  heading and depth (MISSION_CURRENT mission_state COMPLETE). RTL mode flies the RTL leg
  alone;
* rudder = NHSF steering law u([v, r, wrap(psi - psi_d)]), stern plane = NHSF diving law
  u([w, q, theta, z - z_d]), thrust = :class:`controllers.speed.SpeedHold` at the cruise
  speed. Disarmed: fins at 0, thrust 0.

Energy: the battery (``BATT_CAPACITY_WH``) drains by P = ``BATT_HOTEL_W`` + max(0, T u) /
``BATT_ETA`` (thrust power through the propulsive efficiency). Failsafes, each once per
event with a STATUSTEXT and an action (0 none, 1 HOLD, 2 SURFACE, 3 RTL): the battery at
``BATT_LOW_PCT`` (``FS_BATT_ACTION``); the geofence (``FENCE_ENABLE``: deeper than
``FENCE_DEPTH_MAX`` or farther than ``FENCE_RADIUS`` from home; ``FENCE_ACTION``); no
frame from any ground station for ``FS_GCS_TIMEOUT`` s of wall-clock time after one was
heard (``FS_GCS_ACTION``, default 0: the mission goes on).

A parameter change (or DO_CHANGE_SPEED) is synthesised when it arrives (the synthesis
cache makes a repeat free); a design the synthesis refuses (gamma < gamma_min) is refused
with the previous value kept, and an accepted one replaces the laws at the next control step.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from auvsim.errors import ConfigError
from auvsim.physics.simulator import Simulator
from auvsim.physics.start import VehicleStart
from auvsim.physics.trim import trim_thrust_n
from auvsim.runs.controller_factory import Design, design_laws
from auvsim.runs.core import Command, Composition, SteppingCore
from auvsim.runs.pacing import Pacer
from auvsim.runs.record import STATE_CHANNELS
from auvsim.runs.world import World
from auvsim.scenarios.scenario import ControllerConfig
from controllers.angles import wrap_angle
from controllers.base import saturate
from controllers.guidance import PathFollower
from controllers.paths import CirclePath, PathError
from controllers.speed import SpeedHold
from controllers.waypoint_path import WaypointPath
from telemetry.gcs import commands as cmds
from telemetry.gcs import identity as ident
from telemetry.gcs.mission import (
    POSITION_COMMANDS,
    MissionItem,
    MissionProtocol,
    MissionState,
    check_mission,
    flight_sequence,
    invalid_mission,
    item_reached,
    waypoint_ned_m,
)
from telemetry.gcs.params import ParamProtocol, ParamSpec
from telemetry.mavlink.geodesy import DEFAULT_ORIGIN

#: The vehicle's parameters (MAVLink names, <= 16 characters).
PARAM_SPECS = (
    ParamSpec("NHSF_WSU", 1.0, 0.01, 100.0, "control weight W_su of both NHSF laws"),
    ParamSpec("NHSF_GAMMA", 1.0, 1e-4, 100.0, "attenuation gamma (refused below gamma_min)"),
    ParamSpec("NHSF_ORDER", 2, 1, 7, "Taylor order q of the NHSF laws", integer=True),
    ParamSpec("FIN_LIMIT_DEG", 45.0, 1.0, 45.0, "rudder and stern-plane limit [deg]"),
    ParamSpec("GUID_XI_M", 10.0, 1.0, 100.0, "Serret-Frenet look-ahead Xi [m]"),
    ParamSpec("CRUISE_SPEED", 2.0, 1.0, 3.0, "surge speed [m/s] (DO_CHANGE_SPEED sets it)"),
    ParamSpec("WP_RADIUS_M", 5.0, 0.5, 50.0, "default waypoint acceptance radius [m]"),
    ParamSpec("DEPTH_MAX_M", 100.0, 1.0, 500.0, "deepest depth setpoint or waypoint [m]"),
    ParamSpec("SR_TELEM_HZ", 10.0, 0.1, 50.0, "state message rate [Hz, wall clock]"),
    ParamSpec("LOITER_RAD_M", 25.0, 15.0, 500.0, "default NAV_LOITER_TIME radius [m]"),
    ParamSpec("BATT_CAPACITY_WH", 10_000.0, 1.0, 1e6, "battery energy when full [Wh]"),
    ParamSpec("BATT_HOTEL_W", 50.0, 0.0, 5000.0, "electronics and sensors power [W]"),
    ParamSpec("BATT_ETA", 0.5, 0.05, 1.0, "propulsive efficiency: thrust power / battery"),
    ParamSpec("BATT_LOW_PCT", 15.0, 0.0, 50.0, "battery-low failsafe threshold [%]"),
    ParamSpec(
        "FS_BATT_ACTION", 2, 0, 3, "battery low: 0 none 1 HOLD 2 SURFACE 3 RTL", integer=True
    ),
    ParamSpec("FS_GCS_TIMEOUT", 10.0, 1.0, 600.0, "ground-station silence = lost [s, wall]"),
    ParamSpec(
        "FS_GCS_ACTION", 0, 0, 3, "link lost: 0 continue 1 HOLD 2 SURFACE 3 RTL", integer=True
    ),
    ParamSpec("FENCE_ENABLE", 0, 0, 1, "geofence on (1) or off (0)", integer=True),
    ParamSpec("FENCE_ACTION", 2, 0, 3, "fence breach: 0 none 1 HOLD 2 SURFACE 3 RTL", integer=True),
    ParamSpec("FENCE_RADIUS", 1000.0, 10.0, 10_000.0, "geofence radius from home [m]"),
    ParamSpec("FENCE_DEPTH_MAX", 50.0, 1.0, 500.0, "geofence depth limit [m]"),
)
#: Failsafe action values -> mode (0: none).
FAILSAFE_MODES = {1: ident.MODE_HOLD, 2: ident.MODE_SURFACE, 3: ident.MODE_RTL}
#: Parameters whose change re-synthesises the laws.
DESIGN_PARAMS = ("NHSF_WSU", "NHSF_GAMMA", "NHSF_ORDER", "FIN_LIMIT_DEG", "CRUISE_SPEED")
SPEED_RANGE_M_S = (1.0, 3.0)

M_WAYPOINT = 16  # MAV_CMD_NAV_WAYPOINT
M_LOITER = 19  # MAV_CMD_NAV_LOITER_TIME
M_RTL = 20  # MAV_CMD_NAV_RETURN_TO_LAUNCH
M_SPEED = 178  # MAV_CMD_DO_CHANGE_SPEED

VEHICLE_CHANNELS = (
    *STATE_CHANNELS,
    "yaw_desired_rad",
    "depth_desired_m",
    "rudder_cmd_rad",
    "stern_cmd_rad",
    "thrust_cmd_n",
    "speed_desired_m_s",
    "mode",
    "armed",
    "mission_seq",
    "battery_remaining",
    "power_w",
)


@dataclass
class _Step:
    """One item as flown (a DO_JUMP unrolled gives several steps of one item)."""

    seq: int | None  # None: not a mission item (the RTL mode)
    command: int
    point_ned_m: np.ndarray | None = None  # position items and RTL
    radius_m: float = 0.0  # acceptance radius [m]
    value: float = 0.0  # DO_CHANGE_SPEED speed [m/s], NAV_LOITER_TIME time [s]
    loiter_radius_m: float = 0.0  # signed: negative = counter-clockwise


@dataclass
class _Leg:
    follower: PathFollower | None  # None: every point already within reach
    knots_m: dict  # step index -> path parameter of its point
    end: int  # index of the leg's last step


@dataclass
class _MissionRun:
    steps: list
    first: int
    last: int
    mode: int
    index: int = 0
    leg: _Leg | None = None
    loiter: PathFollower | None = None
    loiter_end_s: float = math.inf
    closest_m: dict | None = None


class SimulatedVehicle:
    """One INFANTE flying its own autopilot; see the module docstring.

    Parameters
    ----------
    sim : Simulator
    speed_m_s : float
        Initial cruise speed [m/s].
    start_position_ned_m, start_yaw_rad :
        Initial state (moving at the cruise speed); the heading and depth are held.
    order, wsu, gamma, fin_limit_rad :
        Initial design (the scenario's ``[controller]``), parameters NHSF_ORDER, NHSF_WSU,
        NHSF_GAMMA, FIN_LIMIT_DEG.
    laws : callable, optional
        ``laws(design) -> (steering, depth)`` for a
        :class:`~auvsim.runs.controller_factory.Design` (the scenario's ``[controller]
        kind``, :func:`~auvsim.runs.controller_factory.design_laws`); default the NHSF laws.
    turn_feedforward : controllers.guidance.TurnFeedforward, optional
        Regulate about the steady turn of the task's desired yaw rate while flying the
        scenario's path (as ``auvsim run`` does with ``[guidance] turn_feedforward``).
    origin : (lat [deg], lon [deg], alt [m])
        Home / NED origin.
    system_id, component_id : int
    armed : bool
        Start armed and cruising (default) or disarmed at rest.
    """

    def __init__(
        self,
        sim: Simulator | None = None,
        *,
        speed_m_s: float = 2.0,
        start_position_ned_m=(0.0, 0.0, 0.0),
        start_yaw_rad: float = 0.0,
        order: int = 2,
        wsu: float = 1.0,
        gamma: float = 1.0,
        fin_limit_rad: float = math.radians(45.0),
        origin=DEFAULT_ORIGIN,
        system_id: int = 1,
        component_id: int = 1,
        armed: bool = True,
        laws: Callable | None = None,
        turn_feedforward=None,
    ):
        self.sim = sim or Simulator()
        self.laws = laws or design_laws(ControllerConfig(), self.sim.params)
        self.feedforward = turn_feedforward
        self._yaw_rate_desired = None  # of the task's last guidance step [rad/s]
        self.world = World()  # the run's (begin)
        self.origin = tuple(float(v) for v in origin)
        self.params = ParamProtocol(PARAM_SPECS, self._validate_param, system_id, component_id)
        for name, value in (("NHSF_WSU", wsu), ("NHSF_GAMMA", gamma), ("NHSF_ORDER", order),
                            ("FIN_LIMIT_DEG", math.degrees(fin_limit_rad)),
                            ("CRUISE_SPEED", speed_m_s)):  # fmt: skip
            spec = self.params.specs[name]
            problem = spec.range_problem(float(value))
            if problem:
                raise ConfigError(f"vehicle {name} = {value!r}: {problem}")
            self.params.values[name] = float(value)
        self.design = self._design_from(self.params.values)
        self.steering, self.diving = self.laws(self.design)
        self._pending = None
        self.mission = MissionProtocol(
            system_id, component_id, check=self._check_mission, on_change=self._mission_changed,
            on_set_current=self._set_current,
        )  # fmt: skip
        self.armed = bool(armed)
        self.custom_mode = ident.MODE_HOLD
        self.mission_state = MissionState.NO_MISSION
        self._run: _MissionRun | None = None
        self.task = None  # the scenario's guidance, while the vehicle flies it
        self._outbox: list = []
        self.events: list[dict] = []
        self.start = VehicleStart(
            tuple(start_position_ned_m), float(start_yaw_rad), self.design.speed_m_s,
            at_rest=not armed,
        )  # fmt: skip
        self.state, _ = self.start.reset(self.sim)
        self.endpoint = None  # the ground-station endpoint of the run (run_vehicle)
        self.speed_hold = self._speed_hold(self.design.speed_m_s)
        self.yaw_setpoint_rad = float(start_yaw_rad)
        self.depth_setpoint_m = float(self.state.position_ned_m[2])
        self.consumed_wh = 0.0
        self.power_w = 0.0
        #: Wall-clock seconds since a ground station was last heard (None: never); set by
        #: :func:`run_vehicle` from the endpoint.
        self.link_silence_s: Callable[[], float | None] = lambda: None
        self._alarms: set[str] = set()  # failsafes in force (battery, fence, link)
        self._t_prev: float | None = None

    # ------------------------------------------------------------------ design
    @staticmethod
    def _design_from(values) -> Design:
        return Design(
            speed_m_s=values["CRUISE_SPEED"], order=int(values["NHSF_ORDER"]),
            wsu=values["NHSF_WSU"], gamma=values["NHSF_GAMMA"],
            fin_limit_deg=values["FIN_LIMIT_DEG"],
        )  # fmt: skip

    def _speed_hold(self, speed_m_s: float) -> SpeedHold:
        return SpeedHold(speed_m_s, trim_thrust_n(self.sim.params, speed_m_s))

    def _try_design(self, values) -> str | None:
        design = self._design_from(values)
        try:
            laws = self.laws(design)
        except ConfigError as exc:
            text = str(exc)  # "[controller] (steering plane): gamma = .. is below gamma_min = .."
            found = re.search(r"gamma_min = ([0-9.eE+-]+)", text)
            return f"< gamma_min {float(found.group(1)):.5g}" if found else text[-60:]
        self._pending = (design, laws)
        return None

    def set_param(self, name: str, value: float, where: str = "parameter") -> None:
        """Set a parameter as PARAM_SET would, or raise a ConfigError naming it (``where``
        says how it was given, e.g. ``--param``) with its range."""
        spec = self.params.specs.get(name)
        if spec is None:
            known = ", ".join(self.params.names)
            raise ConfigError(f"{where} {name}: unknown parameter; expected one of {known}")
        problem = self.params.set(name, float(value))
        if problem is not None:
            raise ConfigError(
                f"{where} {name}={value:g}: {problem} (range {spec.minimum:g}..{spec.maximum:g})"
            )

    def _validate_param(self, name: str, value: float) -> str | None:
        """ParamProtocol callback: synthesise a design change now, apply it next step."""
        if name in DESIGN_PARAMS:
            return self._try_design({**self.params.values, name: value})
        if name == "GUID_XI_M" and self._run is not None:
            self._run.follower.lookahead_m = float(value)
        return None

    # ------------------------------------------------------------------ mission
    def _check_mission(self, items):
        check = check_mission(
            items, self.origin, max_depth_m=self.params["DEPTH_MAX_M"],
            max_items=self.mission.max_items, speed_range_m_s=SPEED_RANGE_M_S,
        )  # fmt: skip
        points = [
            (i.seq, waypoint_ned_m(i, self.origin)) for i in items if i.command in POSITION_COMMANDS
        ]
        if check.accepted and self.params["FENCE_ENABLE"]:
            for seq, (north, east, down) in points:
                if (
                    down > self.params["FENCE_DEPTH_MAX"]
                    or math.hypot(north, east) > self.params["FENCE_RADIUS"]
                ):
                    return invalid_mission(f"item {seq}: outside the geofence (FENCE_*)")
        if check.accepted and len(points) > 1:
            try:  # the path through them must exist too (e.g. no vertical-only leg)
                WaypointPath([p for _, p in points])
            except PathError as exc:
                return invalid_mission(str(exc))
        return check

    def _mission_changed(self, items) -> None:
        if self._run is not None and self._run.mode == ident.MODE_MISSION:
            self._leave_mission("mission replaced" if items else "mission cleared")
        self.mission_state = MissionState.NOT_STARTED if items else MissionState.NO_MISSION

    def _set_current(self, seq: int) -> None:
        if self._run is not None and self._run.mode == ident.MODE_MISSION:
            self.start_mission(seq, 0)

    def _leave_mission(self, why: str) -> None:
        was_mission = self._run is not None and self._run.mode == ident.MODE_MISSION
        self._run = None
        if was_mission:
            self.mission_state = MissionState.PAUSED
            self._outbox.append(ident.notice(f"mission left: {why}"))
        self._hold_here()
        self.custom_mode = ident.MODE_HOLD

    def _hold_here(self) -> None:
        self.yaw_setpoint_rad = float(self.state.yaw_rad)
        self.depth_setpoint_m = float(self.state.position_ned_m[2])

    def _step(self, seq: int) -> _Step:
        item = self.mission.items[seq]
        c = item.command
        p1, p2, p3, _ = item.params
        if c in POSITION_COMMANDS:
            point = np.array(waypoint_ned_m(item, self.origin))
            radius = p2 if c == M_WAYPOINT and p2 > 0 else self.params["WP_RADIUS_M"]
            loiter = p3 if p3 != 0 else self.params["LOITER_RAD_M"]
            return _Step(seq, c, point, radius, p1, loiter)
        if c == M_RTL:
            return _Step(seq, c, np.zeros(3), self.params["WP_RADIUS_M"])
        return _Step(seq, c, value=p2)

    def start_mission(self, first: int, last: int) -> cmds.Refusal | None:
        """Fly items ``first..last`` (``last`` 0: to the end) from here; None or a Refusal
        (no mission, items out of range, disarmed)."""
        items = self.mission.items
        if not items:
            return cmds.denied("no mission uploaded")
        last = len(items) - 1 if last == 0 else last
        if not 0 <= first <= last < len(items):
            return cmds.denied(f"items {first}..{last} not in 0..{len(items) - 1}")
        if not self.armed:
            return cmds.denied("disarmed: arm first")
        try:
            order = flight_sequence(items, first, last)
        except ValueError as exc:
            return cmds.denied(str(exc))
        self._run = _MissionRun([self._step(k) for k in order], first, last, ident.MODE_MISSION)
        self._run.closest_m = {}
        self.custom_mode = ident.MODE_MISSION
        self.mission_state = MissionState.ACTIVE
        self.mission.current_seq = first
        self.events.append({"t_s": self.state.time_s, "event": "mission start", "first": first,
                            "last": last})  # fmt: skip
        return None

    def fly_mission(self, items, what: str = "mission") -> None:
        """Accept ``items`` as if a ground station uploaded them and fly them from here, or
        raise :class:`~auvsim.errors.ConfigError` naming ``what`` and the reason."""
        check = self.mission.check(items)
        if not check.accepted:
            raise ConfigError(f"{what}: refused: {check.reason}")
        self.mission.set_items(tuple(items))
        refusal = self.start_mission(0, 0)
        if refusal is not None:
            raise ConfigError(f"{what}: {refusal.reason}")

    def _return_to_launch(self) -> cmds.Refusal | None:
        if not self.armed:
            return cmds.denied("disarmed: arm first")
        if self._run is not None and self._run.mode == ident.MODE_MISSION:
            self._leave_mission("RTL")
        rtl = _Step(None, M_RTL, np.zeros(3), self.params["WP_RADIUS_M"])
        self._run = _MissionRun([rtl], 0, 0, ident.MODE_RTL, closest_m={})
        self.custom_mode = ident.MODE_RTL
        self.events.append({"t_s": self.state.time_s, "event": "rtl start"})
        return None

    def _build_leg(self, start: int) -> _Leg:
        """The path from here through the points of steps ``start..`` up to the next loiter
        or RTL (inclusive)."""
        run = self._run
        here = self.state.position_ned_m.astype(float)
        points, knots_of, end = [here], {}, start
        for k in range(start, len(run.steps)):
            step = run.steps[k]
            end = k
            if step.point_ned_m is None:
                continue
            if np.linalg.norm(step.point_ned_m - points[-1]) >= 1.0:
                points.append(step.point_ned_m)
            knots_of[k] = len(points) - 1
            if step.command != M_WAYPOINT:
                break
        if len(points) < 2:
            return _Leg(None, {}, end)
        path = WaypointPath(np.array(points), start_heading_rad=float(self.state.yaw_rad))
        knots = {k: float(path.knots_m[n]) for k, n in knots_of.items()}
        return _Leg(PathFollower(path, self.params["GUID_XI_M"], 0.0), knots, end)

    def _reached(self, step: _Step, t_s: float, distance_m: float | None = None) -> None:
        run = self._run
        if step.seq is not None:
            self._outbox.append(item_reached(step.seq))
            event = {"t_s": t_s, "event": "reached", "seq": step.seq}
            if distance_m is not None:
                event["distance_m"] = float(distance_m)
            self.events.append(event)
        run.index += 1
        if run.index < len(run.steps) and run.steps[run.index].seq is not None:
            self.mission.current_seq = run.steps[run.index].seq

    def _finish_run(self, t_s: float):
        run = self._run
        self._run = None
        self.custom_mode = ident.MODE_HOLD
        if run.mode == ident.MODE_MISSION:
            seqs = sorted(k for k in run.closest_m if isinstance(k, int))
            self.mission_closest_m = [run.closest_m[k] for k in seqs]
            self.events.append({"t_s": t_s, "event": "mission complete",
                                "closest_m": self.mission_closest_m})  # fmt: skip
            self.mission_state = MissionState.COMPLETE
            self._outbox.append(ident.notice("mission complete"))
        else:
            self.events.append({"t_s": t_s, "event": "rtl complete"})
            self._outbox.append(ident.notice("returned to launch"))
        return self.yaw_setpoint_rad, self.depth_setpoint_m

    def _mission_guidance(self, t_s: float, u: float, v: float):
        run = self._run
        pos = self.state.position_ned_m
        for _ in range(len(run.steps) + 2):  # each pass completes a step or returns
            if run.index >= len(run.steps):
                return self._finish_run(t_s)
            step = run.steps[run.index]
            if step.point_ned_m is None:  # DO_CHANGE_SPEED, DO_JUMP: done when their turn comes
                if step.command == M_SPEED and step.value != -1.0:
                    self._change_speed(step.value)
                self._reached(step, t_s)
                continue
            if run.loiter is not None:
                if t_s >= run.loiter_end_s:
                    run.loiter, run.leg = None, None
                    self._reached(step, t_s)
                    continue
                g = run.loiter(t_s, pos, u, v)
                return g.psi_d_rad, g.z_d_m
            if run.leg is None or run.index > run.leg.end:
                try:
                    run.leg = self._build_leg(run.index)
                except PathError as exc:
                    self._outbox.append(ident.statustext(f"mission aborted: {exc}"))
                    self._leave_mission(str(exc))
                    return self.yaw_setpoint_rad, self.depth_setpoint_m
            leg = run.leg
            g = None if leg.follower is None else leg.follower(t_s, pos, u, v)
            distance = float(np.linalg.norm(step.point_ned_m - pos))
            key = step.seq if step.seq is not None else "rtl"
            run.closest_m[key] = min(run.closest_m.get(key, math.inf), distance)
            passed = g is not None and (
                g.s_r >= leg.knots_m.get(run.index, math.inf) or leg.follower.at_end
            )
            if g is None or distance <= step.radius_m or passed:
                self.yaw_setpoint_rad = float(self.state.yaw_rad if g is None else g.psi_r_rad)
                self.depth_setpoint_m = float(step.point_ned_m[2])
                if step.command == M_LOITER:
                    self._start_loiter(step, t_s)
                    continue
                self._reached(step, t_s, distance)
                if step.command == M_RTL:  # RTL ends the mission
                    run.index = len(run.steps)
                continue
            return g.psi_d_rad, g.z_d_m
        return self.yaw_setpoint_rad, self.depth_setpoint_m

    def _start_loiter(self, step: _Step, t_s: float) -> None:
        """Circle the loiter point at its depth, entering at the vehicle's bearing."""
        run = self._run
        radius = abs(step.loiter_radius_m)
        rate = (1.0 if step.loiter_radius_m > 0 else -1.0) / radius
        north, east, depth = step.point_ned_m
        pos = self.state.position_ned_m
        phase = math.atan2(pos[1] - east, pos[0] - north)
        circle = CirclePath(radius, depth, (north, east), rate, phase)
        run.loiter = PathFollower(circle, self.params["GUID_XI_M"], 0.0)
        run.loiter_end_s = t_s + step.value
        self.events.append({"t_s": t_s, "event": "loiter", "seq": step.seq,
                            "until_s": run.loiter_end_s})  # fmt: skip

    def _change_speed(self, speed_m_s: float) -> str | None:
        problem = self._try_design({**self.params.values, "CRUISE_SPEED": speed_m_s})
        if problem is not None:
            self._outbox.append(ident.statustext(f"speed {speed_m_s:g} m/s refused: {problem}"))
            return problem
        self.params.values["CRUISE_SPEED"] = float(speed_m_s)
        return None

    def fly_task(self, guidance) -> None:
        """Fly a scenario's guidance (``guidance(k, t_s, state) -> GuidanceStep``, e.g.
        :class:`auvsim.runs.tasks.PathGuidance`) in HEADING_DEPTH until it finishes or a
        ground station takes over."""
        guidance.start(1, 1.0)
        self.task = guidance
        self.custom_mode = ident.MODE_HEADING_DEPTH
        kind = getattr(guidance, "kind", type(guidance).__name__)
        self.events.append({"t_s": self.state.time_s, "event": "task start", "kind": kind})

    def _end_task(self, why: str) -> None:
        if self.task is not None:
            self.task = None
            self.events.append({"t_s": self.state.time_s, "event": "task end", "why": why})

    # ------------------------------------------------------------------ VehicleControl
    def apply(self, request) -> cmds.Refusal | None:
        """Carry out a decoded MAVLink request (see :mod:`telemetry.gcs.commands`)."""
        if isinstance(
            request, cmds.SetMode | cmds.SetHeading | cmds.SetDepth | cmds.StartMission
        ):  # a ground station takes over from the scenario's task
            self._end_task(type(request).__name__)
        if isinstance(request, cmds.Arm):
            if request.armed and not self.armed:
                self._hold_here()
            self.armed = request.armed
            return None
        if isinstance(request, cmds.SetMode):
            return self._set_mode(request.custom_mode)
        if isinstance(request, cmds.SetHeading):
            if request.relative:
                yaw = self.state.yaw_rad + request.direction * request.yaw_rad
            else:
                yaw = request.yaw_rad
            self._guided()
            self.yaw_setpoint_rad = wrap_angle(float(yaw))
            return None
        if isinstance(request, cmds.SetDepth):
            if request.depth_m > self.params["DEPTH_MAX_M"]:
                return cmds.denied("deeper than DEPTH_MAX_M")
            self._guided()
            self.depth_setpoint_m = float(request.depth_m)
            return None
        if isinstance(request, cmds.SetSpeed):
            if request.speed_m_s is None:
                return None
            problem = self._try_design({**self.params.values, "CRUISE_SPEED": request.speed_m_s})
            if problem is not None:
                return cmds.denied(problem)
            self.params.values["CRUISE_SPEED"] = float(request.speed_m_s)
            return None
        if isinstance(request, cmds.StartMission):
            return self.start_mission(request.first, request.last)
        if isinstance(request, cmds.SetMissionCurrent):
            if request.seq >= len(self.mission.items):
                return cmds.denied(f"item {request.seq} not in 0..{len(self.mission.items) - 1}")
            self.mission.current_seq = request.seq
            if self._run is not None:
                return self.start_mission(request.seq, 0)
            return None
        return cmds.unsupported(f"{type(request).__name__}")

    def _set_mode(self, mode: int) -> cmds.Refusal | None:
        """Enter a mode of :data:`telemetry.gcs.identity.MODE_NAMES` (the one path every
        mode request takes: DO_SET_MODE, SET_MODE, MISSION_START, NAV_RETURN_TO_LAUNCH,
        the failsafes)."""
        if mode == ident.MODE_MISSION:
            first = 0 if self.mission_state == MissionState.COMPLETE else self.mission.current_seq
            return self.start_mission(first, 0)
        if mode == ident.MODE_RTL:
            return self._return_to_launch()
        if self._run is not None:
            self._leave_mission(f"mode {ident.MODE_NAMES[mode]}")
        elif mode == ident.MODE_HOLD:
            self._hold_here()
        if mode == ident.MODE_SURFACE:
            self.yaw_setpoint_rad = float(self.state.yaw_rad)
            self.depth_setpoint_m = 0.0
        self.custom_mode = mode
        return None

    def _guided(self) -> None:
        """A heading or depth command: leave HOLD/MISSION/RTL/SURFACE for HEADING_DEPTH."""
        if self._run is not None:
            self._leave_mission("heading/depth command")
        if self.custom_mode in (ident.MODE_HOLD, ident.MODE_SURFACE):
            self._hold_here()
        self.custom_mode = ident.MODE_HEADING_DEPTH

    def _task_guidance(self, k: int, t_s: float) -> tuple[float, float]:
        g = self.task(k, t_s, self.state)
        self._yaw_rate_desired = g.yaw_rate_desired_rad_s
        self.yaw_setpoint_rad = float(g.yaw_desired_rad)
        if g.depth_error_m is not None:
            self.depth_setpoint_m = float(self.state.position_ned_m[2] - g.depth_error_m)
        if self.task.finished:
            self._end_task("finished")
            self._hold_here()
            self.custom_mode = ident.MODE_HOLD
            self._outbox.append(ident.notice("scenario task done"))
        return self.yaw_setpoint_rad, self.depth_setpoint_m

    # ------------------------------------------------------------------ energy, failsafes
    @property
    def battery_remaining(self) -> float:
        """State of charge, 0..1."""
        return max(0.0, 1.0 - self.consumed_wh / self.params["BATT_CAPACITY_WH"])

    def battery(self) -> tuple[float, float, float, float, bool]:
        """``(remaining 0..1, power [W], consumed [Wh], capacity [Wh], low)``."""
        return (self.battery_remaining, self.power_w, self.consumed_wh,
                self.params["BATT_CAPACITY_WH"], "battery" in self._alarms)  # fmt: skip

    def fence_ok(self) -> bool | None:
        """None with no geofence enabled, else whether the vehicle is inside it."""
        if not self.params["FENCE_ENABLE"]:
            return None
        return "fence" not in self._alarms

    def _fence_breach(self) -> str | None:
        if not self.params["FENCE_ENABLE"]:
            return None
        north, east, down = self.state.position_ned_m.tolist()
        if down > self.params["FENCE_DEPTH_MAX"]:
            return f"depth {down:.1f} m > FENCE_DEPTH_MAX {self.params['FENCE_DEPTH_MAX']:g}"
        if math.hypot(north, east) > self.params["FENCE_RADIUS"]:
            return f"{math.hypot(north, east):.0f} m > FENCE_RADIUS {self.params['FENCE_RADIUS']:g}"
        return None

    def _failsafes(self) -> None:
        """Raise each failsafe once when its condition starts, clear it when it ends."""
        silence = self.link_silence_s()
        lost = silence is not None and silence > self.params["FS_GCS_TIMEOUT"]
        breach = self._fence_breach()
        low = 100.0 * self.battery_remaining <= self.params["BATT_LOW_PCT"]
        for name, on, action, text in (
            ("battery", low, "FS_BATT_ACTION", f"battery low {100 * self.battery_remaining:.0f}%"),
            ("fence", breach is not None, "FENCE_ACTION", f"fence: {breach}"),
            ("link", lost, "FS_GCS_ACTION", f"ground station lost ({silence or 0:.0f} s)"),
        ):
            if on and name not in self._alarms:
                self._alarms.add(name)
                self._failsafe(name, int(self.params[action]), text)
            elif not on and name in self._alarms and name != "battery":
                self._alarms.discard(name)
                self._outbox.append(ident.notice(f"{name} failsafe cleared"))

    def _failsafe(self, name: str, action: int, text: str) -> None:
        mode = FAILSAFE_MODES.get(action)
        what = "no action" if mode is None else ident.MODE_NAMES[mode]
        if mode is not None and self.armed:
            self._end_task(f"{name} failsafe")
            self._set_mode(mode)
            if name == "fence" and mode == ident.MODE_HOLD:
                self.depth_setpoint_m = min(self.depth_setpoint_m, self.params["FENCE_DEPTH_MAX"])
        self._outbox.append(ident.alarm(f"{text}: {what}"))
        self.events.append({"t_s": self.state.time_s, "event": f"{name} failsafe",
                            "action": what})  # fmt: skip

    def mission_current(self) -> tuple[int, int, int]:
        return self.mission.current_seq, len(self.mission.items), self.mission_state

    def drain_messages(self) -> list:
        out, self._outbox = self._outbox, []
        return out

    # ------------------------------------------------------------------ CommandSource
    channels = VEHICLE_CHANNELS[len(STATE_CHANNELS) :]

    def begin(self, core) -> None:
        self.world = core.world

    def command(self, k: int, state, final: bool) -> Command:
        """This control step's commands from ``state`` (:data:`VEHICLE_CHANNELS` after the
        state's own)."""
        if self._pending is not None:  # an accepted design takes effect now
            design, (self.steering, self.diving) = self._pending
            self._pending = None
            if design.speed_m_s != self.design.speed_m_s:
                self.speed_hold = self._speed_hold(design.speed_m_s)
            self.design = design
        self.state = state
        t_s = state.time_s
        u, v, w, _, q, r = state.nu.tolist()
        self._failsafes()
        if self.custom_mode == ident.MODE_SURFACE:
            self.depth_setpoint_m = 0.0
        self._yaw_rate_desired = None
        if self._run is not None:
            yaw_d, depth_d = self._mission_guidance(t_s, u, v)
        elif self.task is not None:
            yaw_d, depth_d = self._task_guidance(k, t_s)
        else:
            yaw_d, depth_d = self.yaw_setpoint_rad, self.depth_setpoint_m
        if self.armed:
            yaw_measured = self.world.measured_yaw_rad(state.yaw_rad)
            x = np.array([v, r, wrap_angle(yaw_measured - yaw_d)])
            rudder_ff = 0.0
            if self.feedforward is not None and self._yaw_rate_desired is not None:
                v_ss, rudder_ff = self.feedforward.trim(self._yaw_rate_desired)
                x -= (v_ss, self._yaw_rate_desired, 0.0)
            rudder = self.steering(t_s, x)
            if rudder_ff:
                rudder = saturate(rudder_ff + rudder, self.design.fin_limit_rad)
            stern = self.diving(
                t_s, np.array([w, q, state.euler_rad[1], state.position_ned_m[2] - depth_d])
            )
            thrust = self.speed_hold(t_s, u)
        else:
            rudder = stern = thrust = 0.0
        dt = 0.0 if self._t_prev is None else t_s - self._t_prev
        self._t_prev = t_s
        self.consumed_wh += self.power_w * dt / 3600.0  # the power of the previous step
        self.power_w = self.params["BATT_HOTEL_W"] + max(0.0, thrust * u) / self.params["BATT_ETA"]
        values = (
            yaw_d, depth_d, rudder, stern, thrust, self.design.speed_m_s,
            float(self.custom_mode), float(self.armed), float(self.mission.current_seq),
            self.battery_remaining, self.power_w,
        )  # fmt: skip
        return Command(rudder, stern, thrust, values=values)

    def after_step(self, state) -> None:
        self.state = state

    def finish(self) -> dict:
        summary = {
            "events": list(self.events),
            "params": dict(self.params.values),
            "params_refused": [list(r) for r in self.params.refused],
        }
        if self.endpoint is not None:
            s = self.endpoint.stats
            summary["link"] = {
                "frames_received": s.frames_received, "bad_frames": s.bad_frames,
                "signature_rejects": s.signature_rejects, "commands": s.commands,
                "uploads_abandoned": self.mission.uploads_abandoned,
            }  # fmt: skip
        return summary


def vehicle_composition(
    vehicle: SimulatedVehicle,
    endpoint=None,
    *,
    world: World | None = None,
    speed_factor: float = 1.0,
    duration_s: float | None = None,
    metadata: dict | None = None,
    clock: Callable[[], float] | None = None,
    sleep: Callable[[float], object] | None = None,
) -> Composition:
    """``vehicle`` as the command source of a core in ``world``, paced at ``speed_factor``
    times real time, serving ``endpoint`` every control step (run it with ``resume=True``:
    the vehicle is at its start when built and flies on from there)."""
    pacer = Pacer(speed_factor, clock or time.monotonic, sleep or time.sleep)
    core = SteppingCore(vehicle.sim, vehicle.start, world=world, pacer=pacer)
    vehicle.endpoint = endpoint
    if endpoint is not None:
        vehicle.link_silence_s = endpoint.silence_s
    meta = {
        "kind": "vehicle",
        "speed_factor": speed_factor,
        "origin": list(vehicle.origin),
        "world": core.world.describe(),
        **(metadata or {}),
    }
    observers = [] if endpoint is None else [endpoint.service]
    return Composition(core, vehicle, duration_s, meta, observers=observers)


def run_vehicle(
    vehicle: SimulatedVehicle,
    endpoint,
    *,
    should_stop: Callable[[], bool] = lambda: False,
    record_path: str | Path | None = None,
    observers=(),
    **options,
):
    """Fly ``vehicle`` in real time (``speed_factor`` x) until ``should_stop()`` or
    ``duration_s`` of simulated time, serving ``endpoint`` every control step
    (:func:`vehicle_composition`, keywords as there).

    The endpoint sees every row after the other ``observers``. Returns the
    :class:`telemetry.record.RunRecord` (also saved to ``record_path``), whose metadata
    holds the mission events and the endpoint's counters.
    """
    return vehicle_composition(vehicle, endpoint, **options).run(
        record_path=record_path, observers=observers, should_stop=should_stop, resume=True
    )


def mission_items_from_file(path: str | Path) -> list[MissionItem]:
    """Items of a QGroundControl ``.plan`` or a ``QGC WPL 110`` file."""
    from telemetry.gcs.mission import load_plan, load_wpl

    path = Path(path)
    return load_plan(path) if path.suffix == ".plan" else load_wpl(path)


def vehicle_endpoint(vehicle: SimulatedVehicle, url: str, **options):
    """The :class:`telemetry.gcs.vehicle_endpoint.VehicleEndpoint` of ``vehicle`` at ``url``:
    its parameters, mission, origin, limits and telemetry rate (``SR_TELEM_HZ``)."""
    from telemetry.gcs.vehicle_endpoint import VehicleEndpoint
    from telemetry.mavlink.transport import MavlinkUrlError

    try:
        return VehicleEndpoint(
            url, vehicle, vehicle.params, vehicle.mission, origin=vehicle.origin,
            system_id=vehicle.params.system_id, component_id=vehicle.params.component_id,
            telemetry_rate_hz=lambda: vehicle.params["SR_TELEM_HZ"],
            max_depth_m=lambda: vehicle.params["DEPTH_MAX_M"], speed_range_m_s=SPEED_RANGE_M_S,
            **options,
        )  # fmt: skip
    except (MavlinkUrlError, ValueError) as exc:
        raise ConfigError(f"--gcs: {exc}") from exc
    except OSError as exc:
        raise ConfigError(f"--gcs {url}: cannot open the socket ({exc})") from exc
