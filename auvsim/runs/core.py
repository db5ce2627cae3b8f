"""The one stepping core of a single vehicle; what commands its actuators plugs in.

:class:`SteppingCore` owns the run: the start state (:class:`~auvsim.physics.start.VehicleStart`),
the world (:class:`auvsim.runs.world.World`: disturbances and measurement model, sampled
before every control period), physics stepping at the physics rate, the record (kept
whatever ends the run, :class:`auvsim.runs.record.RecordKeeper`), the live observers, one
:class:`~auvsim.runs.pacing.Pacer`, divergence and Ctrl-C. It can be stepped from outside
one control period at a time (:meth:`SteppingCore.reset`, :meth:`SteppingCore.step`,
:meth:`SteppingCore.finish`: a Gymnasium environment, a co-simulation, a user's own outer
loop); :meth:`SteppingCore.run` is that step in a loop. Each cycle::

    command = source.command(k, state, final)   # the source decides (and may block)
    stop if final, or if the source said so (the row is recorded)
    step(command):
        record  [state, *command.values, w1, w2, (ocean), (faults)]   # observers see it
        ctrl <- command (through the world's actuator faults, if any)
        physics <- command.physics_steps (default: one control period)
        pace; state <- physics; the world samples w1, w2 at the new time
    source.after_step(state)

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
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple, Protocol

from auvsim.errors import ConfigError, SimulationDiverged, Terminated
from auvsim.physics.simulator import Simulator, VehicleState
from auvsim.physics.start import VehicleStart
from auvsim.runs.pacing import Pacer
from auvsim.runs.record import STATE_CHANNELS, RecordKeeper, state_row
from auvsim.runs.world import World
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
    """One vehicle in MuJoCo, in its world, stepped for a :class:`CommandSource` or by hand.

    Parameters
    ----------
    sim : Simulator, optional
        Default: a new simulator on ``model/infante.xml``.
    start : VehicleStart, optional
        Where every run (and a restart) begins; default 2 m/s at the origin, heading north.
    world : World, optional
        The disturbances and measurement model (:class:`auvsim.runs.world.World`), sampled
        before every control period; default a quiet world (no disturbance, no noise).
    pacer : Pacer, optional
        Paces simulated time against the wall clock after every physics advance; None:
        as fast as possible. Sources may rebase it (:attr:`pacer`).
    free_surface : bool
        Turn the simulator's free surface on (:meth:`Simulator.enable_free_surface`): a hull
        that reaches the surface floats at its waterline, as a real one does; the record's
        ``surface_breaches`` counts the cycles on which it came out of full submergence.

    Examples
    --------
    Stepped by hand, one control period at a time (:meth:`run` is this loop)::

        state = core.reset(seed=0, channels=laws.channels)
        laws.begin(core)
        while state.time_s < 60.0 - 1e-9:
            state = core.step(laws.command(core.k, state, False))
        record = core.finish(laws.command(core.k, state, True))
    """

    def __init__(
        self,
        sim: Simulator | None = None,
        start: VehicleStart | None = None,
        *,
        world: World | None = None,
        pacer: Pacer | None = None,
        free_surface: bool = False,
    ):
        self.sim = sim or Simulator()
        self.start = start or VehicleStart()
        self.world = world or World()
        self.pacer = pacer
        if free_surface:
            self.sim.enable_free_surface()
        self.surface_breaches = 0
        self._watch_surface = self.sim.ocean is not None and self.sim.ocean.config.free_surface
        self.metadata: dict = {}
        self.state: VehicleState | None = None
        self.k = 0  # control periods stepped in this episode
        self._faults = None  # the world's, from reset
        self._episode: RecordKeeper | None = None
        self._before_close: list[Callable[[], object]] = []

    # ------------------------------------------------------------------ stepping by hand
    def reset(
        self,
        seed: int | None = None,
        *,
        channels: Sequence[str] = (),
        record_path: str | Path | None = None,
        metadata: dict | None = None,
        observers: Sequence[Callable[[float, dict], object]] = (),
        resume: bool = False,
    ) -> VehicleState:
        """Begin an episode: the vehicle at its start (time 0), the world's streams from
        ``seed`` (None: the world's own), a new record; returns the state.

        Parameters
        ----------
        seed : int, optional
            Seed of the world's disturbance streams.
        channels : sequence of str
            Names of the command's ``values`` (:attr:`CommandSource.channels`).
        record_path : path, optional
            NPZ file, written however the episode ends (:meth:`finish`, divergence, Ctrl-C).
        metadata : dict, optional
            The record's metadata (``stopped``: ``"duration"`` unless changed, and how an
            exception ended the episode: ``"interrupted"`` (Ctrl-C), ``"signal"`` (SIGTERM,
            named in ``signal``), ``"diverged"``, ``"error"``; ``outcome``: see
            :class:`~auvsim.runs.record.RecordKeeper`).
        observers : sequence of callable
            Called with every row as ``observer(t_s, {channel: value})``.
        resume : bool
            Go on from the simulator's present state (and time) instead of the start.
        """
        sim = self.sim
        self.world.reset(seed)
        names = (*STATE_CHANNELS, *channels, *World.channels)
        self._ocean = sim.ocean is not None
        if self._ocean:
            names = (*names, *OCEAN_CHANNELS)
        self._faults = self.world.faults  # None: no [faults], nothing applied or recorded
        names = (*names, *self.world.fault_channels)
        self._episode = RecordKeeper(
            names, {"stopped": "duration", **(metadata or {})}, record_path, observers
        )
        self.metadata = self._episode.metadata  # sources may add to it while the run goes
        self._before_close = []
        self.surface_breaches = 0
        self._submerged, self._fraction = True, None  # fraction of this state, if watched
        self.k = 0
        self.state = sim.state() if resume else self.start.reset(sim)[0]
        self._sample_world()
        return self.state

    def step(self, command: Command) -> VehicleState:
        """Record the present state with ``command`` and advance one control period (or
        ``command.physics_steps``) under it; returns the new state.

        Raises
        ------
        SimulationDiverged
            The record so far is kept (saved, and carried as the error's ``record``).
        """
        try:
            sim = self.sim
            faults = self._faults
            if faults is None:
                self._record(command)
                sim.set_command(command.rudder_rad, command.stern_rad, command.thrust_n)
            else:  # the world's actuator faults, on every command whatever its source
                applied = self._actuated(command)
                self._record(command)
                sim.set_command(*applied)
            sim.step(command.physics_steps)
            if self._watch_surface:
                fraction = self._fraction = sim.submerged_fraction()
                below = fraction >= 1.0
                self.surface_breaches += self._submerged and not below
                self._submerged = below
            if self.pacer is not None:
                self.pacer.wait(float(sim.data.time))
            self.state = sim.state()
            self.k += 1
            self._sample_world()
            return self.state
        except BaseException as exc:
            self._close(exc)
            raise

    def finish(self, command: Command | None = None, *, stopped: str | None = None) -> RunRecord:
        """End the episode: record the present state with ``command`` (None: no final row)
        and return the record (saved to the episode's ``record_path``); ``stopped``
        overrides the metadata's ``"stopped"``."""
        if command is not None:
            if self._faults is not None:  # what the final command would reach
                self._actuated(command)
            self._record(command)
        if stopped is not None:
            self.metadata["stopped"] = stopped
        return self._close(None)

    def restart(self) -> VehicleState:
        """Put the vehicle back at its start within the episode (the other side restarted)."""
        self.state, self._fraction = self.start.reset(self.sim)[0], None
        if self.pacer is not None:
            self.pacer.rebase(self.state.time_s)
        self._sample_world()
        return self.state

    def _actuated(self, command: Command) -> tuple[float, float, float]:
        """What reaches the actuators of ``command`` under the world's faults."""
        s, c = self.state, command
        fins = (s.rudder_rad, s.stern_rad)
        return self._faults.actuate(s.time_s, c.rudder_rad, c.stern_rad, c.thrust_n, fins)

    def _sample_world(self) -> None:
        self._world_values = self.world.sample(self.sim, self.state.time_s, self.state)

    def _record(self, command: Command) -> None:
        state = self.state
        row = [*state_row(state), *command.values, *self._world_values]
        if self._ocean:
            row += _ocean_row(self.sim, state, self._fraction)
        if self._faults is not None:
            row += self._faults.values()
        self._episode.append(state.time_s, row)

    def _close(self, exc: BaseException | None) -> RunRecord:
        """Build (and save) the record once, however the episode ended."""
        episode = self._episode
        if episode.record is None:
            for hook in self._before_close:
                hook()
            episode.metadata["surface_breaches"] = self.surface_breaches
            if self._faults is not None and self._faults.counts:
                episode.metadata["fault_counts"] = dict(self._faults.counts)
            if exc is not None:  # not "duration": the run did not get there
                episode.metadata["stopped"] = _stopped_by(exc)
                if isinstance(exc, Terminated):
                    episode.metadata["signal"] = exc.signal_name
            episode.close(exc)
        return episode.record

    # ------------------------------------------------------------------ a whole run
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
        seed: int | None = None,
    ) -> RunRecord:
        """Run ``source`` from the start for ``duration_s`` of simulated time.

        Parameters
        ----------
        source : CommandSource
        duration_s : float or None
            Simulated time [s]: the last row is the first at or after it.
            None: until the source stops the run, ``should_stop()`` or Ctrl-C.
        record_path, metadata, observers, resume, seed
            As :meth:`reset` (``stopped``: ``"duration"``, ``"signal"``, the source's
            reason, or the exception's as there).
        should_stop : callable, optional
            Checked before every cycle; True ends the run (``stopped = "signal"``).

        Returns
        -------
        RunRecord
            Channels ``STATE_CHANNELS + source.channels + World.channels`` (and
            :data:`OCEAN_CHANNELS` with an ocean), one row per cycle, the state before the
            cycle's physics advance.
        """
        sim = self.sim
        t0_s = float(sim.data.time) if resume else 0.0
        end_s = None
        if duration_s is not None:
            if not (math.isfinite(duration_s) and duration_s > 0):
                raise ConfigError(f"duration_s = {duration_s!r}: expected a finite value > 0 s")
            steps = math.ceil(duration_s / sim.control_period_s - 1e-9)
            width = len(STATE_CHANNELS) + len(source.channels) + len(World.channels)
            width += len(OCEAN_CHANNELS) if sim.ocean is not None else 0
            width += len(self.world.fault_channels)
            _check_record_size(duration_s, steps, width, sim.control_period_s)
            end_s = t0_s + duration_s - 0.5 * sim.timestep_s  # t_s accumulates rounding
        meta = {"stopped": "duration" if duration_s is not None else "signal", **(metadata or {})}
        state = self.reset(seed, channels=source.channels, record_path=record_path,
                           metadata=meta, observers=observers, resume=resume)  # fmt: skip
        self._before_close.append(lambda: self.metadata.update(source.finish()))
        command = None
        try:
            with sim.hydrodynamics_installed():
                source.begin(self)
                k = 0
                while True:
                    if should_stop is not None and should_stop():
                        self.metadata["stopped"] = "signal"
                        command = None
                        break
                    final = end_s is not None and state.time_s >= end_s
                    command = source.command(k, state, final)
                    if command.restart:
                        state = self.restart()
                    if final:
                        break
                    if command.stop is not None:
                        self.metadata["stopped"] = command.stop
                        break
                    state = self.step(command)
                    source.after_step(state)
                    k += 1
        except BaseException as exc:
            self._close(exc)
            raise
        return self.finish(command)


@dataclass
class Composition:
    """A run as composed (:mod:`auvsim.runs.compose`): the core in its world, the command
    source, how long, what the record's metadata says, and what to close afterwards.

    :meth:`run` runs it whole; or step :attr:`core` by hand with :attr:`source`
    (:meth:`SteppingCore.reset` with ``channels=source.channels``).
    """

    core: SteppingCore
    source: CommandSource
    duration_s: float | None
    metadata: dict = field(default_factory=dict)
    #: Observers of every run of it, after the run's own (e.g. a ground-station endpoint).
    observers: list[Callable[[float, dict], object]] = field(default_factory=list)
    #: Called once the run has ended, however it ended (sockets, links).
    closers: list[Callable[[], object]] = field(default_factory=list)

    @property
    def sim(self) -> Simulator:
        return self.core.sim

    @property
    def world(self) -> World:
        return self.core.world

    def run(
        self,
        *,
        record_path: str | Path | None = None,
        observers: Sequence[Callable[[float, dict], object]] = (),
        should_stop: Callable[[], bool] | None = None,
        resume: bool = False,
        metadata: dict | None = None,
    ) -> RunRecord:
        """:meth:`SteppingCore.run` of the source for :attr:`duration_s`; then the closers."""
        try:
            return self.core.run(
                self.source, self.duration_s, record_path=record_path,
                metadata={**self.metadata, **(metadata or {})},
                observers=(*observers, *self.observers),
                should_stop=should_stop, resume=resume,
            )  # fmt: skip
        finally:
            for close in self.closers:
                close()


def _stopped_by(exc: BaseException) -> str:
    """The record's ``stopped`` of a run ended by ``exc``: ``"signal"`` (SIGTERM and the
    like, :class:`~auvsim.errors.Terminated`; the record's ``signal`` names it),
    ``"interrupted"`` (Ctrl-C), ``"diverged"`` or ``"error"``."""
    if isinstance(exc, Terminated):
        return "signal"
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted"
    return "diverged" if isinstance(exc, SimulationDiverged) else "error"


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
