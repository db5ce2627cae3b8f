"""The one call signature every runtime controller shares.

A law of your own plugs into auvsim by import path, with no change to auvsim: a scenario's
``[controller] kind = "python"`` with ``factory = "package.module:function"``, or
``auvsim run SCENARIO --controller package.module:function``. The module must be
importable (its folder on ``sys.path``, e.g. through ``PYTHONPATH``). auvsim calls the
factory once per run, before the run starts, as::

    factory(params, scenario) -> Controller | tuple[Controller, Controller | None]

``params`` is the plant's :class:`auvsim.physics.vehicle.VehicleParams` (mass, inertia and
every hydrodynamic coefficient of the model, SI units, body frame FRD) and ``scenario`` the
run's :class:`auvsim.scenarios.scenario.Scenario` (e.g. ``scenario.run.control_period_s``
[s], ``scenario.run.speed_m_s`` [m/s], ``scenario.controller.fin_limit_rad`` [rad]). It
returns the steering law, or the pair ``(steering, depth)``; a depth law is needed, and
used, only when the scenario's path leaves depth 0. Each law follows :class:`Controller`:
it is called once per control period with the plane's error state and returns its fin
command, and :meth:`Controller.reset` is called before the run. (This package imports
nothing from ``auvsim``, so the two types are named here, not imported;
:mod:`auvsim.runs.controller_factory` loads and checks the factory.)
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Controller(Protocol):
    """A feedback law ``command = controller(t_s, x)``.

    ``t_s`` is the simulated time [s]. ``x`` is the plane's error state: steering
    ``[v, r, psi_m - psi_d]`` (sway [m/s], yaw rate [rad/s], measured minus desired yaw
    [rad] wrapped to (-pi, pi]) or diving ``[w, q, theta, z - z_d]`` (heave [m/s], pitch
    rate [rad/s], pitch [rad], depth error [m], positive too deep). The return value is the
    fin command [rad] (rudder or stern plane), already saturated at the controller's limit;
    a positive rudder gives a positive sway force and a negative yaw moment, so a positive
    yaw error asks for a positive rudder.
    """

    def __call__(self, t_s: float, x: np.ndarray) -> float: ...

    def reset(self) -> None:
        """Forget any internal state (integrators, filters) before a new run."""


def saturate(value: float, limit: float) -> float:
    """Clip ``value`` to ``[-limit, limit]``; NaN stays NaN (so the simulator sees it)."""
    if value != value:  # NaN: min/max would silently turn it into a limit
        return value
    return max(-limit, min(limit, value))


class LinearStateFeedback:
    """``u = sat(-K x)``: a stateless linear law (the first-order H-infinity law, stand-ins).

    Parameters
    ----------
    gain : array_like
        Row gain K, same length as x.
    limit_rad : float
        Actuator saturation [rad].
    """

    def __init__(self, gain, limit_rad: float):
        self.gain = np.asarray(gain, dtype=float)
        if limit_rad <= 0:
            raise ValueError(f"limit_rad = {limit_rad}: expected > 0")
        self.limit_rad = float(limit_rad)

    def __call__(self, t_s: float, x: np.ndarray) -> float:
        return saturate(-float(self.gain @ x), self.limit_rad)

    def reset(self) -> None:
        pass
