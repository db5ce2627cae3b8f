"""The PX4 hardware-in-the-loop run: a MAVLink autopilot supplies the actuator commands.

Each control step the simulator's state goes to the autopilot as HIL_SENSOR (+ HIL_GPS at
its own rate) through :class:`telemetry.autopilots.px4_hil.HilBridge` and the autopilot's
actuator outputs
come back as the rudder, stern plane and thrust commands. Until the first actuator message
the vehicle holds its initial command and the loop runs in real time (the autopilot is
booting on our clock); then lockstep, at most ``max_speed_factor`` times real time. The
record is kept however the run ends.
"""

from __future__ import annotations

import time

from auvsim.physics.simulator import Simulator
from auvsim.physics.start import VehicleStart
from auvsim.runs.core import Command, Composition, SteppingCore
from auvsim.runs.pacing import Pacer
from auvsim.runs.record import STATE_CHANNELS, state_row
from auvsim.runs.world import World
from telemetry.autopilots.px4_hil import HilBridge
from telemetry.record import RunRecord

HIL_CHANNELS = (
    *STATE_CHANNELS,
    "rudder_cmd_rad",
    "stern_cmd_rad",
    "thrust_cmd_n",
    "hil_link_ok",
    "hil_started",
)


def hil_composition(
    bridge: HilBridge,
    duration_s: float,
    *,
    sim: Simulator | None = None,
    start: VehicleStart | None = None,
    world: World | None = None,
    max_speed_factor: float | None = None,
    metadata: dict | None = None,
    connect: bool = True,
    depth_hold=None,
) -> Composition:
    """The autopilot behind ``bridge`` as the command source of a core in ``world``, for
    ``duration_s`` of simulated time (start-up included); the bridge is closed when the
    run ends.

    Parameters
    ----------
    bridge : telemetry.autopilots.px4_hil.HilBridge
    duration_s : float
        Simulated time [s], counted from the start of the run (start-up included).
    sim : Simulator, optional
        Default: a new simulator on ``model/infante.xml``; one exchange per control period.
    start : VehicleStart, optional
    world : World, optional
        The disturbances (w1 on the hull; w2 in the yaw the magnetometer and attitude
        messages are computed from); default quiet.
    max_speed_factor : float, optional
        Lockstep at most this many times real time (None: as fast as the autopilot
        answers). A non-lockstep bridge (a real board) always runs in real time.
    connect : bool
        Wait for the autopilot first (:meth:`telemetry.autopilots.px4_hil.HilBridge.connect`).
    depth_hold : auvsim.runs.depth_split.NhsfDepthHold, optional
        The split for an autopilot that cannot hold this hull's depth: the autopilot steers
        and drives the propeller, this law drives the stern plane once the autopilot's
        outputs arrive (its own stern output is recorded as ``autopilot_stern_rad``).

    Its run's record has :data:`HIL_CHANNELS` (+ the world's) at every control step;
    ``hil_link_ok`` is 0 where the fail-safe command was used, ``hil_started`` 0 before the
    first actuator message. The run raises
    :class:`~telemetry.autopilots.px4_hil.AutopilotNotHeardError` or
    :class:`~telemetry.autopilots.px4_hil.AutopilotSilentError` when the autopilot never
    connected or never sent an actuator message (the record is kept).
    """
    core = SteppingCore(sim, start, world=world, pacer=Pacer(1.0))
    meta = {
        "kind": "hil",
        "autopilot": bridge.url,
        "lockstep": bridge.lockstep,
        "timeout_s": bridge.timeout_s,
        "failsafe": bridge.failsafe,
        "duration_s": duration_s,
        "max_speed_factor": max_speed_factor,
        "sensor_noise_seed": getattr(bridge.sensors, "seed", None),
        "world": core.world.describe(),
        **({} if depth_hold is None else {"depth_hold": depth_hold.describe()}),
        **(metadata or {}),
    }
    source = HilExchange(bridge, connect, max_speed_factor, depth_hold)
    return Composition(core, source, duration_s, meta, closers=[bridge.close])


def run_hil(bridge: HilBridge, duration_s: float, *, record_path=None, **options) -> RunRecord:
    """Run :func:`hil_composition` (keywords as there) whole; the record is saved to
    ``record_path`` however the run ends."""
    return hil_composition(bridge, duration_s, **options).run(record_path=record_path)


class HilExchange:
    """Command source of a PX4 HIL run: each cycle the state goes to the autopilot and its
    actuator outputs come back (:meth:`telemetry.autopilots.px4_hil.HilBridge.exchange`).
    Paced in real time until the autopilot's first actuator message, then (lockstep) at
    most ``max_speed_factor`` times real time. The lockstep steps are profiled on the
    link's :class:`telemetry.step_profile.StepProfile` (``metadata["profile"]``)."""

    channels = HIL_CHANNELS[len(STATE_CHANNELS) :]

    def __init__(
        self, bridge: HilBridge, connect: bool, max_speed_factor: float | None, depth_hold=None
    ):
        self.bridge, self.connect, self.max_speed_factor = bridge, connect, max_speed_factor
        self.depth_hold = depth_hold
        if depth_hold is not None:
            self.channels = (*HilExchange.channels, "autopilot_stern_rad")
        self.lockstep_from = None  # (sim time [s], wall time [s]) when lockstep began
        self.state = None
        self.rows = 0

    def begin(self, core) -> None:
        self.core = core
        self.world = core.world
        self.bridge.reset()
        self.bridge.hold((0.0, 0.0, core.start.thrust_n(core.sim.params)))
        if self.connect:
            self.bridge.connect()

    def command(self, k: int, state, final: bool) -> Command:
        sim, bridge = self.core.sim, self.bridge
        profile = bridge.link.profile
        if self.lockstep_from is not None:
            profile.lap("core")
            profile.step()
        self.state = state
        self.rows += 1
        row = dict(zip(STATE_CHANNELS, state_row(state)))
        if self.world.measures_noise:  # the compass reads the world's measured yaw
            row["yaw_rad"] = self.world.measured_yaw_rad(row["yaw_rad"])
        if bridge.navigation is not None:  # the DVL's bottom lock: the world's seafloor
            row["altitude_m"] = sim.altitude_m()
        ax, ay, az = sim.sensor("accelerometer").tolist()  # imu site at the CG, body axes
        row.update(acc_x_m_s2=ax, acc_y_m_s2=ay, acc_z_m_s2=az)
        command = bridge.exchange(state.time_s, row, sim.control_period_s)
        if self.depth_hold is not None:
            rudder, autopilot_stern, thrust = command
            stern = self.depth_hold.stern_rad(state) if bridge.started else autopilot_stern
            command = (rudder, stern, thrust)
        values = (*command, float(bridge.link_ok), float(bridge.started))
        if self.depth_hold is not None:
            values = (*values, autopilot_stern)
        result = Command(*command, values=values)
        if self.lockstep_from is not None:
            profile.lap("decode")
            self.profiled_to_s = state.time_s
        elif bridge.started and bridge.lockstep:
            self.core.pacer.rebase(state.time_s, self.max_speed_factor)
            self.lockstep_from = (state.time_s, time.monotonic())
            self.profiled_to_s = state.time_s
            profile.start()
        return result

    def after_step(self, state) -> None:
        self.state = state

    def finish(self) -> dict:
        b = self.bridge
        summary = dict(
            replies=b.replies, silent_steps=b.silent_steps, startup_steps=b.startup_steps,
            started_at_s=b.started_at_s, gps_messages=b.gps_messages, steps=self.rows,
            odometry_messages=b.odometry_messages, usbl_messages=b.usbl_messages,
        )  # fmt: skip
        summary.update(bad_frames=b.link.bad_frames, unknown_frames=b.link.unknown_frames)
        transport = b.link.transport
        if transport is not None and transport.impairment_counts:
            summary["link_impairment"] = transport.impairment_counts
        if self.lockstep_from is not None and self.state is not None:
            t0, wall0 = self.lockstep_from
            summary.update(lockstep_sim_s=self.state.time_s - t0,
                           lockstep_wall_s=time.monotonic() - wall0)  # fmt: skip
            summary["profile"] = self.bridge.link.profile.summary(self.profiled_to_s - t0)
        return summary
