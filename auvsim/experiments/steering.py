"""Scenario -> controller -> closed-loop run: what ``auvsim run`` and ``auvsim reproduce`` share."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from auvsim.errors import ConfigError
from auvsim.experiments import analysis
from auvsim.physics.frames import wrap_angle
from auvsim.physics.simulator import Simulator
from auvsim.physics.vehicle import Vehicle, load_vehicle
from auvsim.runs.loop import run_steering
from auvsim.scenarios.steering import ControllerConfig, Scenario
from controllers.afpid import INFANTE_YAW_DEFAULTS, AFPIDYaw
from controllers.base import Controller, LinearStateFeedback
from telemetry.record import RunRecord


def synthesised(plane: str, params, **design) -> Controller:
    """``controllers.nhsf.{plane}_controller(params, **design)``; a design that cannot be
    synthesised (γ below γ_min, bad weights) becomes a ConfigError naming [controller]."""
    from controllers import nhsf
    from controllers.hinf_synthesis import SynthesisError

    factory = {"steering": nhsf.steering_controller, "diving": nhsf.diving_controller}[plane]
    try:
        return factory(params, **design)
    except SynthesisError as exc:
        raise ConfigError(f"[controller] ({plane} plane): {exc}") from exc


def steering_controller(config: ControllerConfig, vehicle: Vehicle, speed_m_s: float) -> Controller:
    """The rudder law a scenario's ``[controller]`` section names.

    ``nhsf``: the synthesised law of Taylor order ``config.order``; ``linear``: its
    first-order (linear H-infinity) part as a plain gain; ``afpid``: the fuzzy PID baseline.
    """
    if config.kind == "afpid":
        return AFPIDYaw(replace(INFANTE_YAW_DEFAULTS, limit_rad=config.fin_limit_rad))
    order = 1 if config.kind == "linear" else config.order
    law = synthesised(
        "steering",
        vehicle.params,
        speed_m_s=speed_m_s,
        order=order,
        wsu=config.wsu,
        gamma=config.gamma,
        fin_limit_rad=config.fin_limit_rad,
    )
    if config.kind == "linear":
        return LinearStateFeedback(-np.asarray(law.synthesis.linear_gain), config.fin_limit_rad)
    return law


def run_scenario(
    scenario: Scenario,
    *,
    seed: int | None = None,
    vehicle: Vehicle | None = None,
    controller: Controller | None = None,
    record_path: str | Path | None = None,
    observers: Sequence[Callable[[float, dict], object]] = (),
) -> RunRecord:
    """Run one steering scenario in MuJoCo and return (and optionally save) its record.

    Parameters
    ----------
    scenario : Scenario
        From :func:`auvsim.scenarios.steering.load_scenario`.
    seed : int, optional
        Overrides ``scenario.run.seed`` (noise streams).
    vehicle : Vehicle, optional
        Default: ``model/infante.xml``.
    controller : Controller, optional
        Default: :func:`steering_controller` of the scenario.
    record_path : path, optional
        NPZ file, written even if the run diverges or is interrupted.
    observers : sequence of callable
        Live sinks, see :func:`auvsim.runs.loop.run_steering`.
    """
    vehicle = vehicle or load_vehicle()
    run = scenario.run
    seed = run.seed if seed is None else seed
    controller = controller or steering_controller(scenario.controller, vehicle, run.speed_m_s)
    sim = Simulator(vehicle, timestep_s=run.timestep_s, control_period_s=run.control_period_s)
    w1, w2 = scenario.disturbance.make_noises(seed)
    dist = scenario.disturbance
    return run_steering(
        controller,
        scenario.reference.desired_yaw_rad,
        run.duration_s,
        sim=sim,
        speed_m_s=run.speed_m_s,
        process_disturbance=w1,
        measurement_noise=w2,
        input_coefficients=(dist.c_s1, dist.c_s2, dist.c_s3),
        record_path=record_path,
        metadata={
            "scenario": scenario.name,
            "source": scenario.source,
            "seed": seed,
            "controller": scenario.controller.kind,
            "order": scenario.controller.order,
            "wsu": scenario.controller.wsu,
            "gamma": scenario.controller.gamma,
        },
        observers=observers,
    )


def steering_error_state(record: RunRecord) -> np.ndarray:
    """``x = [v, r, psi - psi_d]`` per sample (true yaw, wrapped) [m/s, rad/s, rad]."""
    return np.column_stack(
        [
            record["v_m_s"],
            record["r_rad_s"],
            wrap_angle(record["yaw_rad"] - record["yaw_desired_rad"]),
        ]
    )


def attenuation(record: RunRecord, wsu: float) -> np.ndarray:
    """R_a(t) of a steering record (paper eq. 32): penalty of eq. (8), disturbance [w1, w2]."""
    p = analysis.steering_penalty(steering_error_state(record), record["rudder_rad"], wsu)
    w = np.column_stack([record["w1"], record["w2"]])
    return analysis.attenuation_ratio(record["t_s"], p, w)


def servo_loop_response(lin, gain_row, omega_rad_s) -> np.ndarray:
    """ψ_d -> ψ of the linearised loop including the fin servo, δ_cmd = K [v, r, ψ − ψ_d].

    Parameters
    ----------
    lin : auvsim.physics.linearize.Linearization
        About straight flight; its rudder-activation row carries the servo lag.
    gain_row : array_like, shape (3,)
        K in the paper's sign (``u[1] = K x``, e.g. ``synthesis.linear_gain``).
    omega_rad_s : array_like
        Frequencies [rad/s].
    """
    names = ["v", "r", "yaw", "rudder"]
    idx = [lin.INDEX[n] for n in names]
    k = np.asarray(gain_row, dtype=float)
    b = lin.b[idx, 0]  # rudder command column
    a_cl = lin.block(names) + np.outer(b, np.append(k, 0.0))
    b_ref = -b * k[2]
    eye = np.eye(len(names))
    return np.array([np.linalg.solve(1j * w * eye - a_cl, b_ref)[2] for w in omega_rad_s])


def sine_sweep_point(
    controller: Controller,
    vehicle: Vehicle,
    omega_rad_s: float,
    amplitude_rad: float,
    *,
    settle_s: float = 60.0,
    periods: int = 3,
) -> tuple[float, float]:
    """Gain and phase [rad] of ψ_d -> ψ in MuJoCo for ψ_d = A sin(ω t), u = 2 m/s, no noise.

    The first ``settle_s`` seconds and one period are discarded; the fit uses the last
    ``periods - 1`` periods (:func:`auvsim.experiments.analysis.sine_gain_phase`).
    """
    period = 2 * np.pi / omega_rad_s
    duration = settle_s + periods * period
    record = run_steering(
        controller, lambda t: amplitude_rad * np.sin(omega_rad_s * t), duration,
        sim=Simulator(vehicle),
    )  # fmt: skip
    keep = record["t_s"] >= duration - (periods - 1) * period
    t = record["t_s"][keep]
    return analysis.sine_gain_phase(
        t, record["yaw_desired_rad"][keep], record["yaw_rad"][keep], omega_rad_s
    )


def telemetry_channels(record: RunRecord) -> dict[str, np.ndarray]:
    """The record's channels plus what the viewer shows beside them: for a steering record
    the attenuation ratio R_a(t) (eq. 32, with the run's ``metadata["wsu"]``)."""
    channels = dict(record.channels)
    if "w1" in channels and "wsu" in record.metadata:
        ratio = attenuation(record, float(record.metadata["wsu"]))
        channels["attenuation_ratio"] = np.nan_to_num(ratio, nan=0.0)
    return channels


def write_recording(record: RunRecord, path: str | Path, vehicle: Vehicle, name: str) -> Path:
    """The run's rerun recording (``.rrd``, in columns, with :func:`telemetry_channels`)."""
    from auvsim.physics.visual_geometry import body_geoms
    from telemetry.rerun_sink import RerunSink

    with RerunSink("save", path, geoms=body_geoms(vehicle.model), recording_id=name) as sink:
        sink.log_record(telemetry_channels(record))
    return Path(path)
