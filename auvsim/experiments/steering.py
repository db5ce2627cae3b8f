"""Steering experiments (paper §5.1): the error state, attenuation R_a (eq. 32), the
linearised and MuJoCo frequency responses, and what a recording of a run shows."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from auvsim.experiments import analysis
from auvsim.physics.simulator import Simulator
from auvsim.physics.vehicle import Vehicle
from auvsim.runs import metrics
from auvsim.runs.loop import run_steering
from controllers.angles import wrap_angle
from controllers.base import Controller
from telemetry.record import RunRecord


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
    p = metrics.steering_penalty(steering_error_state(record), record["rudder_rad"], wsu)
    w = np.column_stack([record["w1_n"], record["w2_rad"]])
    return metrics.attenuation_ratio(record["t_s"], p, w)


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
    return analysis.output_response(a_cl, -b * k[2], names.index("yaw"), omega_rad_s)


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
    if "w1_n" in channels and "wsu" in record.metadata:
        ratio = attenuation(record, float(record.metadata["wsu"]))
        channels["attenuation_ratio"] = np.nan_to_num(ratio, nan=0.0)
    return channels


def write_recording(
    record: RunRecord, path: str | Path, vehicle: Vehicle, name: str, ocean=None
) -> Path:
    """The run's rerun recording (``.rrd``, in columns, with :func:`telemetry_channels`);
    ``ocean``: the waves and seafloor to draw (``auvsim.physics.ocean.ocean_drawing``)."""
    from auvsim.physics.visual_geometry import body_geoms
    from telemetry.rerun.sink import save_recording

    return save_recording(
        telemetry_channels(record), path, geoms=body_geoms(vehicle.model), name=name, ocean=ocean
    )
