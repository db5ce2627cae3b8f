"""The simulated INFANTE as a MAVLink vehicle: it flies its own autopilot (the scenario's
``[controller]``, NHSF by default) with Serret–Frenet guidance, one control step at a time,
commanded by ground stations.

:class:`SimulatedVehicle` is a command source of the stepping core (composed by
:func:`auvsim.runs.compose.compose_vehicle`), plus the vehicle logic MAVLink needs: arming,
modes (:mod:`telemetry.gcs.identity`), setpoints, a mission turned into a
:class:`controllers.waypoint_path.WaypointPath` (:mod:`auvsim.runs.vehicle_mission`),
failsafes (:mod:`auvsim.runs.vehicle_failsafes`), and parameters that re-synthesise the
laws (:mod:`auvsim.runs.vehicle_params`).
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
* rudder = steering law u([v, r, wrap(psi_m - psi_d)]) with the yaw the world measures
  (:meth:`auvsim.runs.world.World.measured_yaw_rad`), stern plane = diving law
  u([w, q, theta, z - z_d]), thrust = :class:`controllers.speed.SpeedHold` at the cruise
  speed. Disarmed: fins at 0, thrust 0.

Energy: the battery (``BATT_CAPACITY_WH``) drains by P = ``BATT_HOTEL_W`` + max(0, T u) /
``BATT_ETA`` (thrust power through the propulsive efficiency). Failsafes, each once per
event with a STATUSTEXT and an action (0 none, 1 HOLD, 2 SURFACE, 3 RTL): the battery at
``BATT_LOW_PCT`` (``FS_BATT_ACTION``); the geofence (``FENCE_ENABLE``: deeper than
``FENCE_DEPTH_MAX`` or farther than ``FENCE_RADIUS`` from home; ``FENCE_ACTION``); no
frame from any ground station for ``FS_GCS_TIMEOUT`` s of wall-clock time after one was
heard (``FS_GCS_ACTION``, default 0: the mission goes on); navigation lost, no DVL lock
nor USBL fix of the instruments the world's ``[faults]`` names for ``FS_NAV_TIMEOUT`` s of
simulated time below the surface (``FS_NAV_ACTION``, default 2: SURFACE, where GPS is;
:mod:`auvsim.runs.vehicle_failsafes`).

A parameter change (or DO_CHANGE_SPEED) is synthesised when it arrives (the synthesis
cache makes a repeat free); a design the synthesis refuses (gamma < gamma_min) is refused
with the previous value kept, and an accepted one replaces the laws at the next control step.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable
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
from auvsim.runs.vehicle_failsafes import Failsafes
from auvsim.runs.vehicle_mission import MissionFlying
from auvsim.runs.vehicle_params import DESIGN_PARAMS, PARAM_SPECS, SPEED_RANGE_M_S
from auvsim.runs.world import World
from auvsim.scenarios.scenario import ControllerConfig
from controllers.angles import wrap_angle
from controllers.base import saturate
from controllers.speed import SpeedHold
from telemetry.gcs import commands as cmds
from telemetry.gcs import identity as ident
from telemetry.gcs.mission import (
    MissionItem,
    MissionProtocol,
    MissionState,
)
from telemetry.gcs.params import ParamProtocol
from telemetry.mavlink.geodesy import DEFAULT_ORIGIN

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


class SimulatedVehicle(MissionFlying, Failsafes):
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
        self._run = None  # the mission or RTL being flown (vehicle_mission)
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
        if name == "GUID_XI_M" and self._run is not None:  # the leg and loiter being flown
            for follower in (self._run.leg and self._run.leg.follower, self._run.loiter):
                if follower is not None:
                    follower.lookahead_m = float(value)
        return None

    def _change_speed(self, speed_m_s: float) -> str | None:
        problem = self._try_design({**self.params.values, "CRUISE_SPEED": speed_m_s})
        if problem is not None:
            self._outbox.append(ident.statustext(f"speed {speed_m_s:g} m/s refused: {problem}"))
            return problem
        self.params.values["CRUISE_SPEED"] = float(speed_m_s)
        return None

    def _hold_here(self) -> None:
        self.yaw_setpoint_rad = float(self.state.yaw_rad)
        self.depth_setpoint_m = float(self.state.position_ned_m[2])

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
        u_r, v_r, w_r = state.nu_water.tolist()[:3]  # what the laws hold: through the water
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
            x = np.array([v_r, r, wrap_angle(yaw_measured - yaw_d)])
            rudder_ff = 0.0
            if self.feedforward is not None and self._yaw_rate_desired is not None:
                v_ss, rudder_ff = self.feedforward.trim(self._yaw_rate_desired)
                x -= (v_ss, self._yaw_rate_desired, 0.0)
            rudder = self.steering(t_s, x)
            if rudder_ff:
                rudder = saturate(rudder_ff + rudder, self.design.fin_limit_rad)
            stern = self.diving(
                t_s,
                np.array(
                    [
                        w_r,
                        q,
                        state.euler_rad[1],
                        self.world.measured_depth_m(state.position_ned_m[2]) - depth_d,
                    ]
                ),
            )
            thrust = self.speed_hold(t_s, u_r)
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
                "impairment": getattr(getattr(self.endpoint, "transport", None),
                                      "impairment_counts", {}),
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
            water_density_kg_m3=vehicle.sim.params["rho_kg_m3"],
            gravity_m_s2=vehicle.sim.params.gravity_m_s2, **options,
        )  # fmt: skip
    except (MavlinkUrlError, ValueError) as exc:
        raise ConfigError(f"--gcs: {exc}") from exc
    except OSError as exc:
        raise ConfigError(f"--gcs {url}: cannot open the socket ({exc})") from exc
