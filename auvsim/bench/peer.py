"""PythonVehicleSimulator (T. I. Fossen, MIT licence), the peer that ``auvsim bench
--convergence`` times and measures beside auvsim: its ``remus100`` AUV under its
``depthHeadingAutopilot`` (dive to 30 m, heading 50 deg, 1525 rpm, a 0.5 m/s current from
170 deg), stepped by its own ``lib/mainLoop.simulate`` with forward Euler at its shipped
0.02 s (upstream cybergalactic/PythonVehicleSimulator at c717e073d7, unmodified).

Its error is measured the way auvsim's is: the same closed loop (its autopilot called every
0.02 s on the state it is given, commands held between calls) integrated by a reference
integrator, here classical RK4 of the *same* equations (its ``dynamics`` and
``attitudeEuler``, see :func:`derivative`) at a finer step; the error is the trajectory
difference (position, yaw) at the 0.02 s samples. It is another vehicle (1.6 m, 31.9 kg,
against INFANTE's 4.4 m), so equal accuracy is equal absolute error in m and deg.

The folder is found through :data:`ENV` or as ``../shared/benchmarks/PythonVehicleSimulator``
from the working directory (a clone beside ``shared/``); :func:`find_folder` says why not
otherwise.
It is imported only here, only when a benchmark asks for it.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from auvsim.errors import ConfigError

#: Environment variable naming the PythonVehicleSimulator folder (the one holding ``src/``).
ENV = "AUVSIM_PVS_DIR"
SIBLING = Path("shared") / "benchmarks" / "PythonVehicleSimulator"
#: ``remus100(...)`` arguments of the README's baseline, and its sample time [s].
REMUS_ARGS = ("depthHeadingAutopilot", 30, 50, 1525, 0.5, 170)
SAMPLE_S = 0.02


def find_folder() -> tuple[Path | None, str]:
    """``(folder, "")`` of PythonVehicleSimulator, or ``(None, reason)`` when absent.

    Raises
    ------
    auvsim.errors.ConfigError
        :data:`ENV` is set but names no PythonVehicleSimulator folder.
    """
    named = os.environ.get(ENV)
    if named:
        folder = Path(named)
        if not (folder / "src" / "python_vehicle_simulator").is_dir():
            raise ConfigError(
                f"{ENV} = {named!r}: no src/python_vehicle_simulator in that folder (expected "
                "a copy of cybergalactic/PythonVehicleSimulator)"
            )
        return folder, ""
    sibling = Path.cwd().parent / SIBLING
    if (sibling / "src" / "python_vehicle_simulator").is_dir():
        return sibling, ""
    return None, (
        f"PythonVehicleSimulator not found: set {ENV} to its folder, or run from a "
        f"directory beside shared/ ({sibling} absent)"
    )


def load(folder: Path) -> SimpleNamespace:
    """Its ``remus100``, ``simulate`` and ``attitudeEuler``, imported from ``folder/src``."""
    src = str(Path(folder) / "src")
    if src not in sys.path:
        sys.path.insert(0, src)
    from python_vehicle_simulator.lib.gnc import attitudeEuler
    from python_vehicle_simulator.lib.mainLoop import simulate
    from python_vehicle_simulator.vehicles import remus100

    return SimpleNamespace(remus100=remus100, simulate=simulate, attitude_euler=attitudeEuler)


def shipped_run(pvs: SimpleNamespace, duration_s: float) -> tuple[np.ndarray, float]:
    """Its own loop as shipped: ``simulate(N, 0.02, remus100(...))``.

    Returns
    -------
    eta : numpy.ndarray, shape (N + 1, 6)
        NED position [m] and Euler angles (roll, pitch, yaw) [rad] at t = i * 0.02 s.
    wall_s : float
        Wall time of the call [s].
    """
    steps = round(duration_s / SAMPLE_S)
    start = time.perf_counter()
    _, data = pvs.simulate(steps, SAMPLE_S, pvs.remus100(*REMUS_ARGS))
    return data[:, :6].copy(), time.perf_counter() - start


def derivative(pvs, vehicle, x: np.ndarray, u_control: np.ndarray) -> np.ndarray:
    """d/dt of ``x = [eta (6), nu (6), actuators (3)]`` under the held ``u_control``.

    Its ``dynamics`` and ``attitudeEuler`` take one Euler step of ``sampleTime``; with
    ``sampleTime = 1`` on copies, the step minus the state is the derivative (to one
    rounding of the state, ~1e-16 m/s). The actuators' lag is its own
    ``(u_c - sat(u)) / T`` (``T_delta``, ``T_n``, limits ``deltaMax_*``, ``nMax``).
    """
    eta, nu, actual = x[:6], x[6:12], x[12:]
    nu_next, _ = vehicle.dynamics(eta, nu.copy(), actual, u_control, 1.0)
    eta_next = pvs.attitude_euler(eta.copy(), nu, 1.0)
    limit = np.array([vehicle.deltaMax_r, vehicle.deltaMax_s, vehicle.nMax])
    lag = np.array([vehicle.T_delta, vehicle.T_delta, vehicle.T_n])
    actual_dot = (u_control - np.clip(actual, -limit, limit)) / lag
    return np.concatenate([eta_next - eta, nu_next - nu, actual_dot])


def rk4_run(pvs: SimpleNamespace, duration_s: float, substeps: int) -> np.ndarray:
    """Its closed loop (autopilot every 0.02 s, as in ``simulate``) with the vehicle
    integrated by classical RK4 at ``0.02 / substeps`` s; eta at t = i * 0.02 s, shape
    (N + 1, 6), as :func:`shipped_run`."""
    vehicle = pvs.remus100(*REMUS_ARGS)
    steps = round(duration_s / SAMPLE_S)
    x = np.concatenate([np.zeros(6), vehicle.nu, vehicle.u_actual]).astype(float)
    h = SAMPLE_S / substeps
    eta = np.empty((steps + 1, 6))
    for i in range(steps + 1):
        eta[i] = x[:6]
        u = np.asarray(vehicle.depthHeadingAutopilot(x[:6].copy(), x[6:12].copy(), SAMPLE_S))
        for _ in range(substeps):
            k1 = derivative(pvs, vehicle, x, u)
            k2 = derivative(pvs, vehicle, x + 0.5 * h * k1, u)
            k3 = derivative(pvs, vehicle, x + 0.5 * h * k2, u)
            k4 = derivative(pvs, vehicle, x + h * k3, u)
            x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return eta


def eta_error(eta: np.ndarray, reference: np.ndarray) -> dict[str, float]:
    """Position (3-D distance [m]) and yaw ([deg], wrapped) errors: max and RMS."""
    from controllers.angles import wrap_angle

    position = np.linalg.norm(eta[:, :3] - reference[:, :3], axis=1)
    yaw = np.degrees(np.abs(wrap_angle(eta[:, 5] - reference[:, 5])))
    return {
        "position_max_m": float(position.max()),
        "position_rms_m": float(np.sqrt(np.mean(position**2))),
        "yaw_max_deg": float(yaw.max()),
        "yaw_rms_deg": float(np.sqrt(np.mean(yaw**2))),
    }
