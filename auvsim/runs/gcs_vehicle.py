"""The simulated INFANTE as a MAVLink vehicle: it flies its own NHSF autopilot with
Serret–Frenet guidance, one control step at a time, commanded by ground stations.

:class:`SimulatedVehicle` is the closed loop of :func:`auvsim.runs.loop.run_closed_loop`
cut into steps, plus the vehicle logic MAVLink needs: arming, modes
(:mod:`telemetry.gcs.identity`), setpoints, a mission turned into a
:class:`controllers.waypoint_path.WaypointPath`, and parameters that re-synthesise the laws.
:func:`run_vehicle` paces it against the wall clock (``speed_factor`` times real time) and
serves a :class:`telemetry.gcs.vehicle_endpoint.VehicleEndpoint` every control step, until
stopped; the record is saved whatever ends it (:class:`auvsim.runs.record.RecordedRun`).

Per control step (``sim.control_period_s``), armed:

* HOLD / HEADING_DEPTH: psi_d = the heading setpoint, z_d = the depth setpoint;
* HEADING_DEPTH flying the scenario's task (:meth:`SimulatedVehicle.fly_task`): psi_d
  (and z_d for a 3-D path) from the scenario's guidance, a
  :class:`auvsim.runs.guidance.YawSchedule` or :class:`auvsim.runs.guidance.PathGuidance`,
  until it finishes (then HOLD) or a ground station sends a heading, depth, mode or mission
  command;
* MISSION: psi_d, z_d from the guidance (eqs. 26-27, look-ahead ``GUID_XI_M``) along the
  path from where the vehicle was when the mission started (tangent = its heading) through
  every waypoint; item k counts as reached -- MISSION_ITEM_REACHED(k), then the next item
  is current -- when the vehicle comes within its acceptance radius (item param2, default
  ``WP_RADIUS_M``) or the virtual target passes it; after the last one the vehicle goes to
  HOLD on the path's final heading and depth (MISSION_CURRENT mission_state COMPLETE);
* rudder = NHSF steering law u([v, r, wrap(psi - psi_d)]), stern plane = NHSF diving law
  u([w, q, theta, z - z_d]), thrust = :class:`controllers.speed.SpeedHold` at the cruise
  speed. Disarmed: fins at 0, thrust 0.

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
from auvsim.runs.core import Command, SteppingCore
from auvsim.runs.pacing import Pacer
from auvsim.runs.record import STATE_CHANNELS
from controllers.angles import wrap_angle
from controllers.guidance import PathFollower
from controllers.paths import PathError
from controllers.speed import SpeedHold
from controllers.waypoint_path import WaypointPath
from telemetry.gcs import commands as cmds
from telemetry.gcs import identity as ident
from telemetry.gcs.mission import (
    MissionItem,
    MissionProtocol,
    MissionState,
    check_mission,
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
)
#: Parameters whose change re-synthesises the laws.
DESIGN_PARAMS = ("NHSF_WSU", "NHSF_GAMMA", "NHSF_ORDER", "FIN_LIMIT_DEG", "CRUISE_SPEED")
SPEED_RANGE_M_S = (1.0, 3.0)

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
)


@dataclass(frozen=True)
class Design:
    """Inputs of the two NHSF syntheses."""

    speed_m_s: float
    order: int
    wsu: float
    gamma: float
    fin_limit_rad: float


def synthesise_laws(params, design: Design):
    """``(steering, diving)`` NHSF laws of a design; ConfigError if the synthesis refuses."""
    from auvsim.runs.controller_factory import synthesised

    kw = dict(
        speed_m_s=design.speed_m_s, order=design.order, wsu=design.wsu, gamma=design.gamma,
        fin_limit_rad=design.fin_limit_rad,
    )  # fmt: skip
    return synthesised("steering", params, **kw), synthesised("diving", params, **kw)


@dataclass
class _MissionRun:
    items: tuple
    first: int
    follower: PathFollower
    knots_m: np.ndarray  # path parameter of each item's waypoint
    points_ned_m: np.ndarray
    radii_m: np.ndarray
    current: int  # index into items
    closest_m: np.ndarray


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
        Initial NHSF design (the scenario's ``[controller]``).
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
    ):
        self.sim = sim or Simulator()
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
        self.steering, self.diving = synthesise_laws(self.sim.params, self.design)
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

    # ------------------------------------------------------------------ design
    @staticmethod
    def _design_from(values) -> Design:
        return Design(
            speed_m_s=values["CRUISE_SPEED"], order=int(values["NHSF_ORDER"]),
            wsu=values["NHSF_WSU"], gamma=values["NHSF_GAMMA"],
            fin_limit_rad=math.radians(values["FIN_LIMIT_DEG"]),
        )  # fmt: skip

    def _speed_hold(self, speed_m_s: float) -> SpeedHold:
        return SpeedHold(speed_m_s, trim_thrust_n(self.sim.params, speed_m_s))

    def _try_design(self, values) -> str | None:
        design = self._design_from(values)
        try:
            laws = synthesise_laws(self.sim.params, design)
        except ConfigError as exc:
            text = str(exc)  # "[controller] (steering plane): gamma = .. is below gamma_min = .."
            found = re.search(r"gamma_min = ([0-9.eE+-]+)", text)
            return f"< gamma_min {float(found.group(1)):.5g}" if found else text[-60:]
        self._pending = (design, laws)
        return None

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
            max_items=self.mission.max_items,
        )  # fmt: skip
        if check.accepted and len(items) > 1:
            try:  # the path through them must exist too (e.g. no vertical-only leg)
                WaypointPath([waypoint_ned_m(i, self.origin) for i in items])
            except PathError as exc:
                return invalid_mission(str(exc))
        return check

    def _mission_changed(self, items) -> None:
        if self._run is not None:
            self._leave_mission("mission replaced" if items else "mission cleared")
        self.mission_state = MissionState.NOT_STARTED if items else MissionState.NO_MISSION

    def _set_current(self, seq: int) -> None:
        if self._run is not None:
            self.start_mission(seq, 0)

    def _leave_mission(self, why: str) -> None:
        self._run = None
        self.mission_state = MissionState.PAUSED
        self._hold_here()
        self.custom_mode = ident.MODE_HOLD
        self._outbox.append(ident.notice(f"mission left: {why}"))

    def _hold_here(self) -> None:
        self.yaw_setpoint_rad = float(self.state.yaw_rad)
        self.depth_setpoint_m = float(self.state.position_ned_m[2])

    def start_mission(self, first: int, last: int) -> cmds.Refusal | None:
        """Fly items ``first..last`` (``last`` 0: to the end) from here; None or a Refusal
        (no mission, items out of range, disarmed, no path through the points)."""
        items = self.mission.items
        if not items:
            return cmds.denied("no mission uploaded")
        last = len(items) - 1 if last == 0 else last
        if not 0 <= first <= last < len(items):
            return cmds.denied(f"items {first}..{last} not in 0..{len(items) - 1}")
        if not self.armed:
            return cmds.denied("disarmed: arm first")
        chosen = items[first : last + 1]
        points = np.array([waypoint_ned_m(i, self.origin) for i in chosen])
        here = self.state.position_ned_m.astype(float)
        lead = 0 if np.linalg.norm(points[0] - here) < 1.0 else 1
        if lead:
            points_all = np.vstack([here, points])
        else:
            points_all = points if len(points) > 1 else np.vstack([points, points + (1, 0, 0)])
        try:
            path = WaypointPath(points_all, start_heading_rad=float(self.state.yaw_rad))
        except PathError as exc:
            return cmds.denied(str(exc))
        default_r = self.params["WP_RADIUS_M"]
        radii = np.array([i.params[1] if i.params[1] > 0 else default_r for i in chosen])
        self._run = _MissionRun(
            chosen, first, PathFollower(path, self.params["GUID_XI_M"], 0.0),
            path.knots_m[lead : lead + len(chosen)], points, radii, 0,
            np.full(len(chosen), np.inf),
        )  # fmt: skip
        self.custom_mode = ident.MODE_MISSION
        self.mission_state = MissionState.ACTIVE
        self.mission.current_seq = first
        self.events.append({"t_s": self.state.time_s, "event": "mission start", "first": first,
                            "last": last})  # fmt: skip
        return None

    def _mission_guidance(self, t_s: float, u: float, v: float):
        run = self._run
        pos = self.state.position_ned_m
        g = run.follower(t_s, pos, u, v)
        distances = np.linalg.norm(run.points_ned_m - pos, axis=1)
        run.closest_m = np.minimum(run.closest_m, distances)
        while run.current < len(run.items) and (
            distances[run.current] <= run.radii_m[run.current]
            or g.s_r >= run.knots_m[run.current]
        ):  # fmt: skip
            seq = run.first + run.current
            self._outbox.append(item_reached(seq))
            self.events.append({"t_s": t_s, "event": "reached", "seq": seq,
                                "distance_m": float(distances[run.current])})  # fmt: skip
            run.current += 1
            self.mission.current_seq = run.first + min(run.current, len(run.items) - 1)
        if run.current >= len(run.items) or run.follower.at_end:
            end = run.follower.path.point(run.follower.path.s_range[1])
            self.yaw_setpoint_rad = float(end.psi_r_rad)
            self.depth_setpoint_m = float(run.points_ned_m[-1][2])
            self.events.append({"t_s": t_s, "event": "mission complete",
                                "closest_m": run.closest_m.tolist()})  # fmt: skip
            self.mission_closest_m = run.closest_m.tolist()
            self._run = None
            self.custom_mode = ident.MODE_HOLD
            self.mission_state = MissionState.COMPLETE
            self._outbox.append(ident.notice("mission complete"))
            return self.yaw_setpoint_rad, self.depth_setpoint_m
        return g.psi_d_rad, g.z_d_m

    def fly_task(self, guidance) -> None:
        """Fly a scenario's guidance (``guidance(k, t_s, state) -> GuidanceStep``, e.g.
        :class:`auvsim.runs.guidance.PathGuidance`) in HEADING_DEPTH until it finishes or a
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
            if request.custom_mode == ident.MODE_MISSION:
                return self.start_mission(self.mission.current_seq, 0)
            if self._run is not None:
                self._leave_mission(f"mode {ident.MODE_NAMES[request.custom_mode]}")
            elif request.custom_mode == ident.MODE_HOLD:
                self._hold_here()
            self.custom_mode = request.custom_mode
            return None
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

    def _guided(self) -> None:
        """A heading or depth command: leave HOLD/MISSION for HEADING_DEPTH."""
        if self._run is not None:
            self._leave_mission("heading/depth command")
        if self.custom_mode == ident.MODE_HOLD:
            self._hold_here()
        self.custom_mode = ident.MODE_HEADING_DEPTH

    def _task_guidance(self, k: int, t_s: float) -> tuple[float, float]:
        g = self.task(k, t_s, self.state)
        self.yaw_setpoint_rad = float(g.yaw_desired_rad)
        if g.depth_error_m is not None:
            self.depth_setpoint_m = float(self.state.position_ned_m[2] - g.depth_error_m)
        if self.task.finished:
            self._end_task("finished")
            self._hold_here()
            self.custom_mode = ident.MODE_HOLD
            self._outbox.append(ident.notice("scenario task done"))
        return self.yaw_setpoint_rad, self.depth_setpoint_m

    def mission_current(self) -> tuple[int, int, int]:
        return self.mission.current_seq, len(self.mission.items), self.mission_state

    def drain_messages(self) -> list:
        out, self._outbox = self._outbox, []
        return out

    # ------------------------------------------------------------------ CommandSource
    channels = VEHICLE_CHANNELS[len(STATE_CHANNELS) :]

    def begin(self, core) -> None:
        pass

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
        if self._run is not None:
            yaw_d, depth_d = self._mission_guidance(t_s, u, v)
        elif self.task is not None:
            yaw_d, depth_d = self._task_guidance(k, t_s)
        else:
            yaw_d, depth_d = self.yaw_setpoint_rad, self.depth_setpoint_m
        if self.armed:
            rudder = self.steering(t_s, np.array([v, r, wrap_angle(state.yaw_rad - yaw_d)]))
            stern = self.diving(
                t_s, np.array([w, q, state.euler_rad[1], state.position_ned_m[2] - depth_d])
            )
            thrust = self.speed_hold(t_s, u)
        else:
            rudder = stern = thrust = 0.0
        values = (
            yaw_d, depth_d, rudder, stern, thrust, self.design.speed_m_s,
            float(self.custom_mode), float(self.armed), float(self.mission.current_seq),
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


def run_vehicle(
    vehicle: SimulatedVehicle,
    endpoint,
    *,
    speed_factor: float = 1.0,
    duration_s: float | None = None,
    should_stop: Callable[[], bool] = lambda: False,
    record_path: str | Path | None = None,
    metadata: dict | None = None,
    observers=(),
    clock: Callable[[], float] | None = None,
    sleep: Callable[[float], object] | None = None,
):
    """Fly ``vehicle`` in real time (``speed_factor`` x) until ``should_stop()`` or
    ``duration_s`` of simulated time, serving ``endpoint`` every control step.

    The vehicle is the command source of a :class:`~auvsim.runs.core.SteppingCore` that goes
    on from where the vehicle is (at ``vehicle.start`` when built); ``duration_s`` counts
    from there. The endpoint sees every row after the other ``observers``.
    Returns the :class:`telemetry.record.RunRecord` (also saved to ``record_path``), whose
    metadata holds the mission events and the endpoint's counters.
    """
    pacer = Pacer(speed_factor, clock or time.monotonic, sleep or time.sleep)
    core = SteppingCore(vehicle.sim, vehicle.start, pacer=pacer)
    vehicle.endpoint = endpoint
    return core.run(
        vehicle,
        duration_s,
        record_path=record_path,
        metadata={
            "kind": "vehicle",
            "speed_factor": speed_factor,
            "origin": list(vehicle.origin),
            **(metadata or {}),
        },  # fmt: skip
        observers=(*observers, *(() if endpoint is None else (endpoint.service,))),
        should_stop=should_stop,
        resume=True,  # the vehicle is at its start when built, and flies on from there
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
