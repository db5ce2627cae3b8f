"""The ArduPilot SITL run: auvsim as the physics backend of SITL's JSON interface.

Lockstep, SITL sets the pace: for each new servo packet the mixer
(:class:`telemetry.autopilots.ardupilot_json.SubMixer` for ArduSub, ``DirectMap`` for Rover / Plane)
turns the PWM outputs into rudder, stern plane and thrust, the simulator advances
``ceil(1 / (frame_rate * dt))`` physics steps (one at the default dt = 1 / 400 s, SITL's
rate), and the new state goes back as one JSON frame. Queued packets are drained and only
the newest is answered; a repeated frame count (SITL re-sends after a second of silence) is
skipped without reply, as ArduPilot's own example backends do, so that a stall cannot leave
stale replies queued; a smaller count (SITL restarted) resets the vehicle. The hull is kept
at or below the free surface (one warning). When SITL falls silent for ``timeout`` seconds
the command becomes the fail-safe (fins 0, thrust 0), one warning is given and the run ends;
the record is kept however the run ends.
"""

from __future__ import annotations

import warnings
from pathlib import Path

from auvsim.errors import ConfigError
from auvsim.physics import inertial_sensors, navigation_sensors
from auvsim.physics.simulator import Simulator
from auvsim.physics.start import VehicleStart
from auvsim.runs.core import Command, Composition, SteppingCore
from auvsim.runs.pacing import Pacer
from auvsim.runs.record import STATE_CHANNELS, state_row
from auvsim.runs.world import World
from telemetry.autopilots.ardupilot_json import (
    FrameTracker,
    JsonSitlEndpoint,
    SitlTimeoutWarning,
    SubMixer,
    physics_steps,
    state_json,
)
from telemetry.autopilots.navigation import ArduSubNavigationLink
from telemetry.record import RunRecord

#: Record channels: the state at the start of each frame, the command SITL sent for it,
#: the frame count, the episode (incremented when SITL restarts: ``t_s`` starts again at 0)
#: and whether the link was up (0 only in the final fail-safe row).
SITL_CHANNELS = (
    *STATE_CHANNELS,
    "rudder_cmd_rad",
    "stern_cmd_rad",
    "thrust_cmd_n",
    "frame_count",
    "episode",
    "sitl_link_ok",
)
FAILSAFE_COMMAND = (0.0, 0.0, 0.0)
#: SITL's default physics rate (``SIM_RATE_HZ``) and so the default step.
SITL_RATE_HZ = 400
#: 2 m/s at 2 m depth: below the surface, where ArduSub's water barometer is right.
DEFAULT_START = VehicleStart(position_ned_m=(0.0, 0.0, 2.0))


def sitl_composition(
    endpoint: JsonSitlEndpoint,
    duration_s: float | None = None,
    *,
    sim: Simulator | None = None,
    start: VehicleStart | None = None,
    world: World | None = None,
    mixer=None,
    sensor_noise: inertial_sensors.SensorNoise = inertial_sensors.OFF,
    seed: int = 0,
    startup_timeout_s: float | None = None,
    max_speed_factor: float | None = None,
    metadata: dict | None = None,
    navigation: navigation_sensors.NavigationSuite | None = None,
    navigation_link: ArduSubNavigationLink | None = None,
) -> Composition:
    """ArduPilot SITL behind ``endpoint`` as the command source of a core in ``world``,
    until ``duration_s`` or until SITL is silent; the endpoint and the navigation link are
    closed when the run ends.

    Parameters
    ----------
    endpoint : telemetry.autopilots.ardupilot_json.JsonSitlEndpoint
    duration_s : float, optional
        Simulated time [s] of the current episode after which the run ends; None: until
        SITL falls silent (or Ctrl-C).
    sim : Simulator, optional
        Default: a new simulator on ``model/infante.xml`` at dt = 1/400 s.
    start : auvsim.physics.start.VehicleStart, optional
        Initial state (also after a SITL restart); default 2 m/s at 2 m depth
        (:data:`DEFAULT_START`).
    world : World, optional
        The disturbances (w1 on the hull; w2 in the yaw of the JSON attitude, from which
        SITL computes its compass); default quiet.
    mixer : SubMixer or DirectMap, optional
        PWM -> (rudder, stern, thrust); default :class:`SubMixer` (ArduSub SimpleROV-3).
    sensor_noise, seed
        IMU noise (:mod:`auvsim.physics.inertial_sensors`) on the JSON ``imu`` fields; default
        off (SITL adds its own sensor noise, e.g. ``SIM_BARO_RND``).
    startup_timeout_s : float, optional
        Wait for the first packet [s]; default ``endpoint.timeout_s``.
    max_speed_factor : float, optional
        At most this many times real time (None: as fast as SITL asks).
    navigation : auvsim.physics.navigation_sensors.NavigationSuite, optional
        DVL and USBL read after every frame; their readings go to ArduSub over
        ``navigation_link`` (both or neither).
    navigation_link : telemetry.autopilots.navigation.ArduSubNavigationLink, optional
        The MAVLink link to ArduSub's serial port (VISION_POSITION_DELTA, GPS_INPUT).

    Its run's record has :data:`SITL_CHANNELS` (+ the world's and the ocean's), one row per
    stepped frame plus a final row (the last state; on silence with the fail-safe command
    and ``sitl_link_ok`` = 0).
    """
    if (navigation is None) != (navigation_link is None):
        raise ConfigError("run_sitl: give navigation and navigation_link together, or neither")
    if sim is None:
        dt = 1.0 / SITL_RATE_HZ
        sim = Simulator(timestep_s=dt, control_period_s=dt)
    startup = endpoint.timeout_s if startup_timeout_s is None else startup_timeout_s
    mixer = mixer or SubMixer()
    core = SteppingCore(sim, start or DEFAULT_START, world=world, pacer=Pacer(max_speed_factor),
                        free_surface=True)  # fmt: skip
    exchange = SitlExchange(endpoint, mixer, sensor_noise, seed, startup)
    exchange.navigation, exchange.navigation_link = navigation, navigation_link
    meta = {
        "kind": "sitl",
        "endpoint": f"udp:{endpoint.address[0]}:{endpoint.port}",
        "timeout_s": endpoint.timeout_s,
        "startup_timeout_s": startup,
        "duration_s": duration_s,
        "timestep_s": sim.timestep_s,
        "max_speed_factor": max_speed_factor,
        "mixer": repr(mixer),
        "world": core.world.describe(),
        **(metadata or {}),
    }
    closers = [endpoint.close, *(() if navigation_link is None else (navigation_link.close,))]
    return Composition(core, exchange, duration_s, meta, closers=closers)


def run_sitl(
    endpoint: JsonSitlEndpoint,
    duration_s: float | None = None,
    *,
    record_path: str | Path | None = None,
    **options,
) -> RunRecord:
    """Serve ArduPilot SITL from ``endpoint``: :func:`sitl_composition` (keywords as there)
    run whole; the record is saved to ``record_path`` however the run ends."""
    return sitl_composition(endpoint, duration_s, **options).run(record_path=record_path)


class SitlExchange:
    """Command source of an ArduPilot SITL run: one servo packet in, the mixer's command,
    one JSON state frame back per frame (see the module docstring); counters end up in the
    record's metadata, and the wall time of the frames after the first, split by phase, in
    ``metadata["profile"]`` (the endpoint's :class:`telemetry.step_profile.StepProfile`)."""

    channels = SITL_CHANNELS[len(STATE_CHANNELS) :]

    def __init__(self, endpoint, mixer, sensor_noise, seed, startup_timeout_s):
        self.endpoint, self.mixer = endpoint, mixer
        self.startup_timeout_s = startup_timeout_s
        self.imu = inertial_sensors.ImuModel(sensor_noise, seed)
        self.tracker = FrameTracker()
        self.frames = self.duplicates = self.resets = self.episode = 0
        self.frame_rate_hz = self.steps_per_frame = 0
        self.sender = None
        self.end = "interrupted"
        self.command_now = FAILSAFE_COMMAND
        self.frame_count = -1.0
        self.navigation = self.navigation_link = None
        self.profiled_s = 0.0  # sim time of the profiled frames [s]

    def begin(self, core) -> None:
        self.sim = core.sim
        self.world = core.world
        self.imu.reset()
        self._reset_navigation()

    def _reset_navigation(self) -> None:
        if self.navigation is not None:
            self.navigation.reset()
            self.navigation_link.reset()

    def _row(self, link_ok: float) -> tuple:
        return (*self.command_now, self.frame_count, self.episode, link_ok)

    def command(self, k: int, state, final: bool) -> Command:
        profile = self.endpoint.profile
        if profile.started:
            profile.lap("core")
        if final:
            self.end = "duration"
            return Command(*self.command_now, values=self._row(1.0))
        while True:
            timeout = self.endpoint.timeout_s if self.sender else self.startup_timeout_s
            received = self.endpoint.receive_latest(timeout)
            if received is None:
                return self._silent(state, timeout)
            packet, self.sender = received
            kind = self.tracker.update(packet.frame_count)
            if kind != "duplicate":
                break
            self.duplicates += 1  # a re-send: its answer is already on its way
        restart = kind == "reset"
        if restart:  # SITL restarted: the core puts the vehicle back at its start
            self.resets += 1
            self.episode += 1
            self.imu.reset()
            self._reset_navigation()
            self.command_now = FAILSAFE_COMMAND
        self.frame_count = float(packet.frame_count)
        self.command_now = self.mixer.command(packet.pwm, previous=self.command_now)
        self.frame_rate_hz = packet.frame_rate
        self.steps_per_frame = physics_steps(packet.frame_rate, self.sim.timestep_s)
        result = Command(
            *self.command_now, values=self._row(1.0), physics_steps=self.steps_per_frame,
            restart=restart,
        )  # fmt: skip
        if not profile.started:
            profile.start()
        else:
            profile.lap("decode")
            profile.step()
            self.profiled_s += self.steps_per_frame * self.sim.timestep_s
        return result

    def _silent(self, state, timeout: float) -> Command:
        self.end = "sitl silent"
        what = "servo packet" if self.sender else "servo packet yet (is SITL running?)"
        warnings.warn(
            f"ArduPilot SITL silent: no {what} within {timeout:.3g} s on "
            f"udp:{self.endpoint.address[0]}:{self.endpoint.port} at t = "
            f"{state.time_s:.3f} s; fail-safe: fins and thrust zero, run ends",
            SitlTimeoutWarning,
            stacklevel=4,
        )
        self.command_now = FAILSAFE_COMMAND
        return Command(*FAILSAFE_COMMAND, values=self._row(0.0), stop="sitl silent")

    def after_step(self, state) -> None:
        profile = self.endpoint.profile
        profile.lap("core")
        self.frames += 1
        row = dict(zip(STATE_CHANNELS, state_row(state)))
        if self.world.measures_noise:  # SITL's compass comes from the attitude sent
            row["yaw_rad"] = self.world.measured_yaw_rad(row["yaw_rad"])
        frame_row = dict(row)
        if self.world.faults is not None:  # SITL's barometer reads the JSON position's depth
            frame_row["down_m"] = self.world.measured_depth_m(frame_row["down_m"])
        self.endpoint.reply(self.state_frame(state, frame_row), self.sender)
        if self.navigation is not None:
            row["altitude_m"] = self.sim.altitude_m()  # the DVL's bottom lock: the world's floor
            readings = self.navigation.sample(state.time_s, row)
            profile.lap("sensors")
            self.navigation_link.send(state.time_s, readings, row)
            profile.lap("encode")  # the navigation link's messages, sent without waiting

    def state_frame(self, state, row: dict) -> bytes:
        """The JSON frame of ``state`` (``row``: its :data:`STATE_CHANNELS`, updated here):
        truth, with the IMU model's gyro and accelerometer."""
        dt_s = self.steps_per_frame * self.sim.timestep_s
        acc = self.sim.sensor("accelerometer")  # imu site at the CG, body axes
        gyro, acc = self.imu.measure((row["p_rad_s"], row["q_rad_s"], row["r_rad_s"]), acc, dt_s)
        row.update(acc_x_m_s2=acc[0], acc_y_m_s2=acc[1], acc_z_m_s2=acc[2])
        row.update(p_rad_s=gyro[0], q_rad_s=gyro[1], r_rad_s=gyro[2])
        self.endpoint.profile.lap("sensors")
        return state_json(state.time_s, row)

    def finish(self) -> dict:
        return {
            "end": self.end,
            "frames": self.frames,
            "duplicates": self.duplicates,
            "drained": self.endpoint.drained,
            "replies": self.endpoint.replies,
            "resets": self.resets,
            "lost_frames": self.tracker.lost,
            "bad_packets": self.endpoint.bad_packets,
            "foreign_packets": getattr(self.endpoint, "foreign_packets", 0),
            "resent_replies": getattr(self.endpoint, "resent_replies", 0),
            "link_impairment": getattr(self.endpoint, "impairment_counts", {}),
            "frame_rate_hz": self.frame_rate_hz,
            "steps_per_frame": self.steps_per_frame,
            "sitl_address": None if self.sender is None else f"{self.sender[0]}:{self.sender[1]}",
            "navigation": None
            if self.navigation_link is None
            else {"url": self.navigation_link.url, **self.navigation_link.counts},
            "profile": self.endpoint.profile.summary(self.profiled_s)
            if self.endpoint.profile.started
            else None,
        }
