"""The one composition point: a scenario becomes a world, a simulator, a task, controllers,
a command source and the stepping core that runs them.

Every command composes its run here and only here: ``auvsim run``, ``reproduce`` and
campaign rows (:func:`compose_run`: the onboard laws), ``auvsim vehicle``
(:func:`compose_vehicle`: the ground-station vehicle's mode machine), ``auvsim hil``
(:func:`compose_hil`: PX4 over MAVLink HIL) and ``auvsim sitl`` (:func:`compose_sitl`:
ArduPilot's JSON backend). Each returns a :class:`~auvsim.runs.core.Composition`: run it
whole (``composition.run(record_path=...)``) or step its core by hand::

    from auvsim.runs.compose import compose_run

    run = compose_run("steering", duration_s=20.0)
    core, laws = run.core, run.source
    state = core.reset(channels=laws.channels)
    laws.begin(core)
    while state.time_s < 20.0 - 1e-9:
        state = core.step(laws.command(core.k, state, False))
    record = core.finish(laws.command(core.k, state, True))

The pieces are built by the same functions for every command: :func:`world_for` (the
scenario's ``[ocean]`` and ``[disturbance]``), :func:`simulator_for` (the model in that
world at the scenario's rates), :func:`task_for` (its yaw schedule or path) and
:func:`auvsim.runs.controller_factory.scenario_controllers` (its ``[controller]``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path

from auvsim.errors import ConfigError
from auvsim.physics.simulator import Simulator
from auvsim.physics.vehicle import Vehicle, load_vehicle
from auvsim.runs.controller_factory import scenario_controllers, turn_feedforward
from auvsim.runs.core import Composition
from auvsim.runs.loop import closed_loop
from auvsim.runs.tasks import PathGuidance, YawSchedule
from auvsim.runs.world import World
from auvsim.scenarios.scenario import Scenario, load_scenario, with_duration
from controllers.base import Controller
from telemetry.record import RunRecord


def scenario_of(scenario: Scenario | str | Path) -> Scenario:
    """A :class:`Scenario` as given, or loaded by name or path."""
    return scenario if isinstance(scenario, Scenario) else load_scenario(scenario)


def world_for(scenario: Scenario, seed: int | None = None) -> World:
    """The world of ``scenario``: its ``[disturbance]`` streams from ``seed`` (default its
    ``[run] seed``), its ``[ocean]`` and its ``[faults]``."""
    seed = scenario.run.seed if seed is None else int(seed)
    return World(scenario.disturbance, seed, scenario.ocean, faults=scenario.faults)


def simulator_for(
    world: World,
    vehicle: Vehicle | None = None,
    *,
    timestep_s: float | None = None,
    control_period_s: float = 0.1,
) -> Simulator:
    """The model (default ``model/infante.xml``) in ``world``'s ocean at these rates [s]."""
    return Simulator(
        vehicle or load_vehicle(), timestep_s=timestep_s, control_period_s=control_period_s,
        ocean=world.ocean,
    )  # fmt: skip


def task_for(scenario: Scenario) -> YawSchedule | PathGuidance:
    """What the scenario asks the vehicle to do: follow its ``[path]`` (Serret-Frenet
    guidance) or track its ``[reference]`` yaw schedule."""
    if scenario.follows_path:
        g = scenario.guidance
        return PathGuidance(scenario.path, g.lookahead_m, scenario.s0,
                            integral_gain=g.integral_gain)  # fmt: skip
    return YawSchedule(scenario.reference.desired_yaw_rad)


def compose_run(
    scenario: Scenario | str | Path,
    *,
    seed: int | None = None,
    duration_s: float | None = None,
    vehicle: Vehicle | None = None,
    sim: Simulator | None = None,
    controllers: tuple[Controller, Controller | None] | None = None,
) -> Composition:
    """The onboard laws of ``scenario`` in its world (``auvsim run``, reproduce, campaigns).

    Parameters
    ----------
    scenario : Scenario or str or pathlib.Path
        The experiment; a name or path is loaded with
        :func:`auvsim.scenarios.scenario.load_scenario`.
    seed : int, optional
        Overrides ``[run] seed`` (the disturbance streams).
    duration_s : float, optional
        Overrides ``[run] duration_s`` [s].
    vehicle : Vehicle, optional
        Default: ``model/infante.xml``.
    sim : Simulator, optional
        Default: :func:`simulator_for` the scenario's world at its timestep and control
        period (a given one must carry that world's ocean).
    controllers : (steering, depth or None), optional
        Default :func:`auvsim.runs.controller_factory.scenario_controllers` of the scenario.
    current_ned_m_s : array_like, shape (3,)
        A constant current of a campaign row, NED [m/s] (:class:`Simulator`).
    """
    scenario = with_duration(scenario_of(scenario), duration_s)
    run, c = scenario.run, scenario.controller
    world = world_for(scenario, seed)
    if sim is None:
        sim = simulator_for(world, vehicle, timestep_s=run.timestep_s,
                            control_period_s=run.control_period_s)  # fmt: skip
    steering, depth = controllers or scenario_controllers(scenario, sim.params)
    feedforward = None
    if scenario.follows_path and scenario.guidance.turn_feedforward:
        feedforward = turn_feedforward(sim.params, run.speed_m_s)
    return closed_loop(
        task_for(scenario),
        steering,
        run.duration_s,
        depth_controller=depth,
        sim=sim,
        world=world,
        speed_m_s=run.speed_m_s,
        start_position_ned_m=scenario.start.position_ned_m,
        start_yaw_rad=scenario.start_yaw_rad,
        turn_feedforward=feedforward,
        fin_limit_rad=c.fin_limit_rad,
        metadata={
            "scenario": scenario.name,
            "source": scenario.source,
            "seed": world.seed,
            "controller": c.kind if controllers is None else "custom",
            "controller_factory": c.factory if controllers is None else None,
            "order": c.order,
            "wsu": c.wsu,
            "gamma": c.gamma,
        },
    )


def run_scenario(
    scenario: Scenario | str | Path,
    *,
    record_path: str | Path | None = None,
    observers: Sequence[Callable[[float, dict], object]] = (),
    **options,
) -> RunRecord:
    """Run one scenario in MuJoCo and return (and optionally save) its record:
    :func:`compose_run` (keywords as there), run whole.

    Parameters
    ----------
    record_path : path, optional
        NPZ file, written even if the run diverges or is interrupted.
    observers : sequence of callable
        Live sinks, called with every row as ``observer(t_s, {channel: value})``.
    """
    return compose_run(scenario, **options).run(record_path=record_path, observers=observers)


def compose_vehicle(
    scenario: Scenario | str | Path,
    *,
    vehicle: Vehicle | None = None,
    seed: int | None = None,
    depth_m: float | None = None,
    system_id: int = 1,
    armed: bool = True,
    params: Sequence[tuple[str, float]] = (),
    params_field: str = "parameter",
    mission_items=None,
    mission_what: str = "mission",
    task: bool = False,
    gcs_url: str | None = None,
    endpoint_options: dict | None = None,
    speed_factor: float = 1.0,
    duration_s: float | None = None,
) -> Composition:
    """The scenario's vehicle as a MAVLink vehicle (``auvsim vehicle``): the
    :class:`~auvsim.runs.gcs_vehicle.SimulatedVehicle` in the scenario's world, flying
    the laws of its ``[controller]`` (any kind, re-designed when a ground station changes
    NHSF_* parameters), from its start, at its speed.

    Parameters
    ----------
    scenario : Scenario or str or pathlib.Path
    vehicle : Vehicle, optional
        The model; default ``model/infante.xml``.
    seed : int, optional
        Overrides ``[run] seed`` (the disturbance streams).
    depth_m : float, optional
        Start depth [m] instead of the scenario's (>= 0).
    system_id : int
        MAVLink system id (1..255).
    armed : bool
        Start armed and cruising, or disarmed at rest.
    params : sequence of (name, value)
        Vehicle parameters set at start, as PARAM_SET would (checked against their ranges;
        ``params_field`` names where they were given in errors).
    mission_items : list of telemetry.gcs.mission.MissionItem, optional
        A mission flown from the start (``mission_what`` names it in errors).
    task : bool
        Fly the scenario's yaw schedule or path until a ground station takes over.
    gcs_url : str, optional
        The ground-station endpoint (:func:`~auvsim.runs.gcs_vehicle.vehicle_endpoint`
        with ``endpoint_options``; its ``impairment`` by default the scenario's ``[link.gcs]``,
        :mod:`auvsim.scenarios.link_table`); None: no link (closed with the run).
    speed_factor : float
        At most this many times real time (``math.inf``: as fast as it computes).
    duration_s : float, optional
        Simulated time [s]; None: until stopped.
    """
    from auvsim.runs.controller_factory import design_laws
    from auvsim.runs.gcs_vehicle import SimulatedVehicle, vehicle_composition, vehicle_endpoint

    scenario = scenario_of(scenario)
    run, c = scenario.run, scenario.controller
    if not 0 < system_id < 256:
        raise ConfigError(f"system id {system_id}: expected 1..255")
    if mission_items is not None and task:
        raise ConfigError("mission and task: give one, the vehicle flies one at a time")
    position = [float(v) for v in scenario.start.position_ned_m]
    if depth_m is not None:
        if not (math.isfinite(depth_m) and depth_m >= 0):
            raise ConfigError(f"start depth {depth_m!r}: expected a depth >= 0 m")
        position[2] = float(depth_m)
    yaw = scenario.start_yaw_rad
    if yaw is None:
        yaw = task_for(scenario).initial_yaw_rad()
    world = world_for(scenario, seed)
    sim = simulator_for(world, vehicle, timestep_s=run.timestep_s,
                        control_period_s=run.control_period_s)  # fmt: skip
    feedforward = None
    if scenario.follows_path and scenario.guidance.turn_feedforward:
        feedforward = turn_feedforward(sim.params, run.speed_m_s)
    laws = design_laws(c, sim.params, follows_path=scenario.follows_path, scenario=scenario)
    simulated = SimulatedVehicle(
        sim, speed_m_s=run.speed_m_s, start_position_ned_m=position, start_yaw_rad=yaw,
        order=c.order, wsu=c.wsu, gamma=c.gamma, fin_limit_rad=c.fin_limit_rad,
        system_id=system_id, armed=armed, laws=laws, turn_feedforward=feedforward,
    )  # fmt: skip
    for name, value in params:
        simulated.set_param(name, value, params_field)
    if mission_items is not None:
        simulated.fly_mission(mission_items, mission_what)
    if task:
        simulated.fly_task(task_for(scenario))
    endpoint = None
    if gcs_url is not None:
        options = dict(endpoint_options or {})
        if options.get("impairment") is None:  # the scenario's [link.gcs] unless given
            options["impairment"] = scenario.link.get("gcs")
        endpoint = vehicle_endpoint(simulated, gcs_url, **options)
    composition = vehicle_composition(
        simulated, endpoint, world=world, speed_factor=speed_factor, duration_s=duration_s,
        metadata={"scenario": scenario.name, "source": scenario.source,
                  "scenario_controller": c.kind},
    )  # fmt: skip
    if endpoint is not None:
        composition.closers.append(endpoint.close)
    return composition


def bridged_world(settings) -> World:
    """The world of a bridged scenario (:class:`auvsim.scenarios.bridged.BridgedScenario`):
    its ``[disturbance]`` (none without one) with streams from its ``[sensors] seed``, its
    ``[ocean]``, its instruments' ``[sensors]`` noise and its ``[faults]``."""
    from auvsim.scenarios.scenario import QUIET

    s = settings.sensors
    return World(settings.disturbance or QUIET, s.seed or 0, settings.ocean,
                 sensor_noise=s.noise("[sensors]"), sensor_seed=s.seed or 0,
                 faults=settings.faults)  # fmt: skip


def compose_hil(
    settings,
    *,
    vehicle: Vehicle | None = None,
    hitl: bool = False,
    connect_timeout_s: float = 60.0,
    startup_timeout_s: float = 60.0,
    failsafe: str = "zero",
    origin=None,
    ground_truth: bool = False,
    depth_hold_m: float | None = None,
    speed_factor: float | None = None,
    metadata: dict | None = None,
    autopilot_field: str = "[autopilot] url",
    link_impairment=None,
) -> Composition:
    """PX4 (SITL, or a board with ``hitl``) flies the vehicle over MAVLink HIL in the world
    of ``settings`` (``auvsim hil``).

    Parameters
    ----------
    settings : auvsim.scenarios.bridged.BridgedScenario
        Resolved settings (every value set: the command's defaults <- the file <- flags).
    vehicle : Vehicle, optional
        The model; default ``model/infante.xml``.
    hitl : bool
        A real board: no lockstep, never wait for replies, real time.
    connect_timeout_s, startup_timeout_s : float
        Wait for PX4 to connect, then for its first actuator message [s].
    failsafe : str
        Command when the autopilot falls silent (:data:`telemetry.autopilots.px4_hil.FAILSAFES`).
    origin : (lat [deg], lon [deg], alt [m]), optional
        Geodetic origin of the NED frame; default :data:`telemetry.mavlink.geodesy.DEFAULT_ORIGIN`.
    ground_truth : bool
        Send HIL_STATE_QUATERNION from the start.
    depth_hold_m : float, optional
        The depth split: auvsim's NHSF diving law holds this depth [m] on the stern plane.
    speed_factor : float, optional
        Lockstep at most this many times real time (None: as fast as PX4 answers).
    autopilot_field : str
        Where the autopilot URL came from, for errors (e.g. ``--autopilot``).
    link_impairment : telemetry.mavlink.impairment.LinkImpairment, optional
        Latency, jitter, loss, duplication and reordering of the autopilot link
        (``--link-impair``; :mod:`telemetry.mavlink.impairment`); default: the scenario's
        ``[link.autopilot]`` (:mod:`auvsim.scenarios.link_table`), if any.
    """
    from auvsim.physics.inertial_sensors import SensorSuite, wmm_field_ned_gauss
    from auvsim.runs.hil import hil_composition
    from telemetry.autopilots.px4_hil import HilBridge
    from telemetry.autopilots.px4_hil_actuators import HilChannelMap
    from telemetry.mavlink.geodesy import DEFAULT_ORIGIN
    from telemetry.mavlink.transport import MavlinkBindError

    a, c, s = settings.autopilot, settings.channels, settings.sensors
    origin = tuple(DEFAULT_ORIGIN if origin is None else origin)
    world = bridged_world(settings)
    vehicle = vehicle or load_vehicle()
    period_s = 1.0 / a.rate_hz
    timestep_s = period_s if period_s < vehicle.model.opt.timestep else None
    try:
        sim = simulator_for(world, vehicle, timestep_s=timestep_s, control_period_s=period_s)
    except ConfigError as exc:
        raise ConfigError(f"[autopilot] rate_hz = {a.rate_hz:g} Hz: {exc}") from None
    try:
        channel_map = HilChannelMap(*c.outputs, *c.signs)
    except ValueError as exc:
        raise ConfigError(f"[channels] (--channels/--signs): {exc}") from None
    navigation = world.faulty_navigation(settings.navigation.suite(s.seed, world.ocean))
    if link_impairment is None:  # the scenario's [link.autopilot] unless given
        link_impairment = (settings.link or {}).get("autopilot")
    try:
        bridge = HilBridge(
            a.url, timeout_s=a.timeout_s, lockstep=not hitl, connect_timeout_s=connect_timeout_s,
            startup_timeout_s=startup_timeout_s, failsafe=failsafe, channel_map=channel_map,
            origin=origin,
            sensors=world.faulty_sensors(
                SensorSuite(world.sensor_noise, wmm_field_ned_gauss(*origin), world.sensor_seed,
                            **sim.params.water)
            ),
            navigation=navigation, gps=settings.gps.mode,
            gps_rate_hz=settings.gps.rate_hz, send_ground_truth=ground_truth,
            impairment=link_impairment,
        )  # fmt: skip
    except (MavlinkBindError, ValueError) as exc:
        raise ConfigError(f"{autopilot_field} {a.url}: {exc}") from None
    depth_hold = None
    if depth_hold_m is not None:
        from auvsim.runs.depth_split import NhsfDepthHold

        depth_hold = NhsfDepthHold(depth_hold_m, sim.params,
                                   speed_m_s=settings.start.speed_m_s or 2.0)  # fmt: skip
    return hil_composition(
        bridge, a.duration_s, sim=sim, start=vehicle_start(settings.start), world=world,
        max_speed_factor=speed_factor, depth_hold=depth_hold,
        metadata={"command": "hil", "scenario": settings.name,
                  "sensor_noise": s.preset, "sensor_noise_overrides": dict(s.overrides),
                  **(metadata or {})},
    )  # fmt: skip


def compose_sitl(
    settings,
    *,
    vehicle: Vehicle | None = None,
    timestep_s: float | None = None,
    startup_timeout_s: float = 120.0,
    speed_factor: float | None = None,
    metadata: dict | None = None,
    autopilot_field: str = "[autopilot] url",
    adopt_running_sitl: bool = False,
    link_impairment=None,
) -> Composition:
    """The vehicle as the physics backend of ArduPilot SITL (JSON) in the world of
    ``settings`` (``auvsim sitl``); ``settings``, ``vehicle``, ``metadata`` and
    ``autopilot_field`` as :func:`compose_hil`.

    Parameters
    ----------
    timestep_s : float, optional
        Physics step [s]; default 1/400 s (:data:`auvsim.runs.sitl.SITL_RATE_HZ`).
    startup_timeout_s : float
        Wait for SITL's first packet [s].
    speed_factor : float, optional
        At most this many times real time (None: as fast as SITL asks).
    adopt_running_sitl : bool
        Serve a SITL already flying with another backend (its first packet past frame
        :data:`~telemetry.autopilots.ardupilot_json.FRESH_SITL_MAX_FRAME`); default: serve
        only one started for this run, the first sender (the endpoint's ``max_first_frame``
        and ``lock_peer``).
    link_impairment : telemetry.mavlink.impairment.LinkImpairment, optional
        As :func:`compose_hil`'s, on the JSON link (re-sent frames are then answered).
    """
    from auvsim.runs.sitl import SITL_RATE_HZ, sitl_composition
    from telemetry.autopilots.ardupilot_json import (
        FRESH_SITL_MAX_FRAME,
        JsonSitlEndpoint,
        SitlEndpointError,
    )
    from telemetry.mavlink.transport import MavlinkUrlError, parse_url

    a, s = settings.autopilot, settings.sensors
    world = bridged_world(settings)
    timestep_s = timestep_s or 1.0 / SITL_RATE_HZ
    sim = simulator_for(world, vehicle, timestep_s=timestep_s, control_period_s=timestep_s)
    mixer = sitl_mixer(settings.channels)
    url = parse_url(a.url)
    if link_impairment is None:  # the scenario's [link.autopilot] unless given
        link_impairment = (settings.link or {}).get("autopilot")
    try:
        endpoint = JsonSitlEndpoint(
            url.host, url.port, timeout_s=a.timeout_s,
            max_first_frame=None if adopt_running_sitl else FRESH_SITL_MAX_FRAME,
            impairment=link_impairment,
        )  # fmt: skip
    except SitlEndpointError as exc:
        raise ConfigError(f"{autopilot_field} {a.url}: {exc}") from None
    navigation = world.faulty_navigation(settings.navigation.suite(s.seed, world.ocean))
    navigation_link = None
    if navigation is not None:
        from telemetry.autopilots.navigation import ArduSubNavigationLink

        try:
            navigation_link = ArduSubNavigationLink(settings.navigation.url)
        except MavlinkUrlError as exc:
            endpoint.close()
            raise ConfigError(f"[navigation] url (--nav-link): {exc}") from None
    return sitl_composition(
        endpoint, a.duration_s, sim=sim, start=vehicle_start(settings.start), world=world,
        mixer=mixer, sensor_noise=world.sensor_noise, seed=world.sensor_seed,
        startup_timeout_s=startup_timeout_s, max_speed_factor=speed_factor,
        navigation=navigation, navigation_link=navigation_link,
        metadata={"command": "sitl", "frame": settings.channels.frame,
                  "scenario": settings.name, **(metadata or {})},
    )  # fmt: skip


def vehicle_start(start):
    """The :class:`~auvsim.physics.start.VehicleStart` of resolved ``[start]`` settings."""
    from auvsim.physics.start import VehicleStart

    return VehicleStart(
        position_ned_m=(0.0, 0.0, start.depth_m), yaw_rad=math.radians(start.yaw_deg),
        speed_m_s=start.speed_m_s, at_rest=bool(start.at_rest),
    )  # fmt: skip


def sitl_mixer(channels):
    """The PWM -> actuator map of resolved ``[channels]`` settings (ArduSub's SimpleROV-5
    fin demixer, SimpleROV-3, or one servo per actuator)."""
    from telemetry.autopilots.ardupilot_json import (
        SITL_CHANNEL_MAP,
        DirectMap,
        PwmRange,
        SubFinMixer,
        SubMixer,
    )

    if channels.frame == "direct":
        return DirectMap(SITL_CHANNEL_MAP)
    (rs, ss, ts), (rk, sk, tk) = channels.signs, channels.scales
    kind = SubFinMixer if channels.frame == "simplerov5" else SubMixer
    try:
        return kind(
            pwm=PwmRange(*channels.pwm_range_us), rudder_sign=rs, stern_sign=ss,
            thrust_sign=ts, rudder_scale=rk, stern_scale=sk, thrust_scale=tk,
        )  # fmt: skip
    except ValueError as exc:
        raise ConfigError(f"[channels] (--signs/--scales/--pwm-range): {exc}") from None
