"""The one stepping core of a single vehicle; what commands its actuators plugs in.

:class:`SteppingCore` owns the run: the start state (:class:`~auvsim.physics.start.VehicleStart`),
physics stepping at the physics rate, the record (kept whatever ends the run,
:class:`auvsim.runs.record.RecordedRun`), the live observers, one
:class:`~auvsim.runs.pacing.Pacer`, divergence and Ctrl-C. Each cycle::

    command = source.command(k, state, final)   # the source decides (and may block)
    record  [state, *command.values]            # observers see the row
    stop if final, or if the source said so
    ctrl <- command; physics <- command.physics_steps (default: one control period)
    pace; state <- physics; source.after_step(state)

A :class:`CommandSource` is anything with that protocol: the onboard laws and their guidance
(:mod:`auvsim.runs.loop`), the PX4 HIL bridge (:mod:`auvsim.runs.hil`), the ArduPilot JSON
backend (:mod:`auvsim.runs.sitl`), the ground-station vehicle's mode machine
(:mod:`auvsim.runs.gcs_vehicle`). This module is the only place outside ``auvsim/physics``
that steps MuJoCo for a single vehicle (``tests/test_architecture.py``); the fleet
(:mod:`auvsim.runs.fleet`) is its vectorised twin.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NamedTuple, Protocol

from auvsim.errors import ConfigError
from auvsim.physics.simulator import Simulator, VehicleState
from auvsim.physics.start import VehicleStart
from auvsim.runs.pacing import Pacer
from auvsim.runs.record import STATE_CHANNELS, RecordedRun, state_row
from telemetry.record import RunRecord

#: Record channels of a run with an ocean, after the source's (absent in still water):
#: water velocity at the hull (current and waves, NED [m/s]), the free-surface elevation
#: above it (up [m]), its altitude above the seafloor ([m], NaN without one) and the
#: submerged fraction of the hull.
OCEAN_CHANNELS = ("water_north_m_s", "water_east_m_s", "water_down_m_s",
                  "surface_elevation_m", "altitude_m", "submerged_fraction")  # fmt: skip

#: Largest record a run of known duration may hold in memory [bytes] (float64 rows; the
#: recorder's doubling may briefly hold twice this): a longer run is refused before it starts.
MAX_RECORD_BYTES = 2 * 1024**3


class Command(NamedTuple):
    """What a command source decides for one cycle (immutable; a named tuple because one is
    built every control step).

    Attributes
    ----------
    rudder_rad, stern_rad, thrust_n : float
        Actuator commands (MuJoCo clamps them to the servos' ranges).
    values : sequence of float
        The source's record channels (:attr:`CommandSource.channels`), in order.
    wrench_body : 6 floats, optional
        External wrench on the hull, body FRD [N, N m] (disturbances), held until changed;
        None: unchanged.
    physics_steps : int, optional
        Physics steps to advance; None: one control period of the simulator.
    stop : str, optional
        Record this row and end the run; the record's ``metadata["stopped"]`` says this.
    restart : bool
        Reset the vehicle to its start before this row (the other side restarted).
    """

    rudder_rad: float
    stern_rad: float
    thrust_n: float
    values: Sequence[float] = ()
    wrench_body: Sequence[float] | None = None
    physics_steps: int | None = None
    stop: str | None = None
    restart: bool = False


class CommandSource(Protocol):
    """What commands the actuators, cycle by cycle (see the module docstring)."""

    #: Record channels after :data:`~auvsim.runs.record.STATE_CHANNELS`.
    channels: tuple[str, ...]

    def begin(self, core: SteppingCore) -> None:
        """Called once inside the run, after the vehicle is at its start."""

    def command(self, k: int, state: VehicleState, final: bool) -> Command:
        """The command for cycle ``k`` at ``state``; ``final``: the last row of the run
        (recorded, not stepped: a source that waits for a peer should not wait)."""

    def after_step(self, state: VehicleState) -> None:
        """Called with the new state after each physics advance (and pacing)."""

    def finish(self) -> dict:
        """Metadata of the source, merged into the record however the run ended."""


class SteppingCore:
    """One vehicle in MuJoCo, stepped for a :class:`CommandSource`.

    Parameters
    ----------
    sim : Simulator, optional
        Default: a new simulator on ``model/infante.xml``.
    start : VehicleStart, optional
        Where every run (and a restart) begins; default 2 m/s at the origin, heading north.
    pacer : Pacer, optional
        Paces simulated time against the wall clock after every physics advance; None:
        as fast as possible. Sources may rebase it (:attr:`pacer`).
    free_surface : bool
        Turn the simulator's free surface on (:meth:`Simulator.enable_free_surface`): a hull
        that reaches the surface floats at its waterline, as a real one does; the record's
        ``surface_breaches`` counts the cycles on which it came out of full submergence.
    """

    def __init__(
        self,
        sim: Simulator | None = None,
        start: VehicleStart | None = None,
        *,
        pacer: Pacer | None = None,
        free_surface: bool = False,
    ):
        self.sim = sim or Simulator()
        self.start = start or VehicleStart()
        self.pacer = pacer
        if free_surface:
            self.sim.enable_free_surface()
        self.surface_breaches = 0
        self._watch_surface = self.sim.ocean is not None and self.sim.ocean.config.free_surface
        self.metadata: dict = {}

    def reset(self) -> VehicleState:
        """Put the vehicle at its start (time 0); returns the state."""
        state, _ = self.start.reset(self.sim)
        return state

    def run(
        self,
        source: CommandSource,
        duration_s: float | None,
        *,
        record_path: str | Path | None = None,
        metadata: dict | None = None,
        observers: Sequence[Callable[[float, dict], object]] = (),
        should_stop: Callable[[], bool] | None = None,
        resume: bool = False,
    ) -> RunRecord:
        """Run ``source`` from the start for ``duration_s`` of simulated time.

        Parameters
        ----------
        source : CommandSource
        duration_s : float or None
            Simulated time [s]: the last row is the first at or after it.
            None: until the source stops the run, ``should_stop()`` or Ctrl-C.
        record_path : path, optional
            NPZ file, written however the run ends (divergence, Ctrl-C, a source's error).
        metadata : dict, optional
            Merged into the record's metadata (``stopped``: ``"duration"``, ``"signal"`` or
            the source's reason; ``outcome``: see :class:`~auvsim.runs.record.RecordedRun`).
        observers : sequence of callable
            Called with every row as ``observer(t_s, {channel: value})``.
        should_stop : callable, optional
            Checked before every cycle; True ends the run (``stopped = "signal"``).
        resume : bool
            Go on from the simulator's present state (and time) instead of the start;
            ``duration_s`` then counts from the present time.

        Returns
        -------
        RunRecord
            Channels ``STATE_CHANNELS + source.channels`` (and :data:`OCEAN_CHANNELS` with
            an ocean), one row per cycle, the state before the cycle's physics advance.
        """
        sim = self.sim
        t0_s = float(sim.data.time) if resume else 0.0
        ocean = sim.ocean is not None
        channels = (*STATE_CHANNELS, *source.channels, *(OCEAN_CHANNELS if ocean else ()))
        end_s = None
        if duration_s is not None:
            if not (math.isfinite(duration_s) and duration_s > 0):
                raise ConfigError(f"duration_s = {duration_s!r}: expected a finite value > 0 s")
            steps = math.ceil(duration_s / sim.control_period_s - 1e-9)
            _check_record_size(duration_s, steps, len(channels), sim.control_period_s)
            end_s = t0_s + duration_s - 0.5 * sim.timestep_s  # t_s accumulates rounding
        self.surface_breaches = 0
        submerged, fraction = True, None  # fraction: of this state, once the surface is watched
        stopped = "duration" if duration_s is not None else "signal"
        run = RecordedRun(
            channels, {"stopped": stopped, **(metadata or {})}, record_path, observers
        )
        self.metadata = run.metadata  # sources may add to it while the run goes
        state = sim.state() if resume else self.reset()
        with run as recorder, sim.hydrodynamics_installed():
            try:
                source.begin(self)
                k = 0
                while True:
                    if should_stop is not None and should_stop():
                        run.metadata["stopped"] = "signal"
                        break
                    final = end_s is not None and state.time_s >= end_s
                    command = source.command(k, state, final)
                    if command.restart:
                        state, fraction = self.reset(), None
                        if self.pacer is not None:
                            self.pacer.rebase(state.time_s)
                    row = [*state_row(state), *command.values]
                    recorder.append(
                        state.time_s, row + _ocean_row(sim, state, fraction) if ocean else row
                    )
                    if final:
                        break
                    if command.stop is not None:
                        run.metadata["stopped"] = command.stop
                        break
                    sim.set_command(command.rudder_rad, command.stern_rad, command.thrust_n)
                    if command.wrench_body is not None:
                        sim.set_external_wrench(command.wrench_body)
                    sim.step(command.physics_steps)
                    if self._watch_surface:
                        fraction = sim.submerged_fraction()
                        below = fraction >= 1.0
                        self.surface_breaches += submerged and not below
                        submerged = below
                    if self.pacer is not None:
                        self.pacer.wait(float(sim.data.time))
                    state = sim.state()
                    source.after_step(state)
                    k += 1
            finally:
                run.metadata.update(source.finish(), surface_breaches=self.surface_breaches)
        return run.record


def _ocean_row(sim: Simulator, state: VehicleState, fraction: float | None) -> list[float]:
    """The :data:`OCEAN_CHANNELS` values at ``state`` (``fraction``: its submerged fraction,
    when already computed)."""
    n, e, _ = state.position_ned_m
    altitude = sim.altitude_m()
    return [
        *sim.water_velocity_list(),
        sim.surface_elevation_m(n, e),
        math.nan if altitude is None else altitude,
        sim.submerged_fraction() if fraction is None else fraction,
    ]


def _check_record_size(duration_s, steps, n_channels, control_period_s) -> None:
    record_bytes = (steps + 1) * (n_channels + 1) * 8
    if record_bytes > MAX_RECORD_BYTES:
        raise ConfigError(
            f"duration_s = {duration_s!r}: the record would need {record_bytes / 1024**3:.3g} "
            f"GiB in memory ({steps + 1} rows of {n_channels + 1} float64 channels); "
            f"at most {MAX_RECORD_BYTES / 1024**3:g} GiB, i.e. duration_s <= "
            f"{MAX_RECORD_BYTES // ((n_channels + 1) * 8) * control_period_s:.4g} s"
        )
