"""The split for an autopilot that cannot hold this hull's depth: it steers, auvsim holds
the depth.

A fin-steered hull changes depth through pitch. The shipped PX4 build has no loop that
turns a depth error into a stern-plane angle (docs/px4.md "Depth"), so, as issue 17
names it, the autopilot keeps the rudder and the propeller and auvsim's NHSF diving law
(the paper's synthesis of the diving plane, :func:`auvsim.runs.controller_factory.synthesised`)
drives the stern plane to ``depth_m``: delta_s = u([w, q, theta, z - depth_m]).
"""

from __future__ import annotations

import math

import numpy as np

from auvsim.errors import ConfigError


class NhsfDepthHold:
    """auvsim's NHSF diving law holding ``depth_m`` [m, down positive] on the stern plane.

    Parameters
    ----------
    depth_m : float
        Depth setpoint [m], >= 0.
    params : VehicleParams
        The hull's coefficients (``Simulator.params``).
    speed_m_s : float
        Surge speed the law is synthesised for [m/s] (the autopilot's cruise).
    order, wsu, gamma : NHSF design (as ``[controller]``).
    fin_limit_rad : float
        Stern-plane limit [rad].
    """

    def __init__(
        self,
        depth_m: float,
        params,
        *,
        speed_m_s: float = 2.0,
        order: int = 2,
        wsu: float = 1.0,
        gamma: float = 1.0,
        fin_limit_rad: float = math.radians(45.0),
    ):
        from auvsim.runs.controller_factory import synthesised

        if not (math.isfinite(depth_m) and depth_m >= 0.0):
            raise ConfigError(f"depth hold {depth_m!r} m: expected a finite depth >= 0 m")
        if not (math.isfinite(speed_m_s) and speed_m_s > 0.0):
            raise ConfigError(f"depth hold speed {speed_m_s!r} m/s: expected > 0 m/s")
        self.depth_m = float(depth_m)
        self.speed_m_s = float(speed_m_s)
        self.law = synthesised("diving", params, speed_m_s=speed_m_s, order=order, wsu=wsu,
                               gamma=gamma, fin_limit_rad=fin_limit_rad)  # fmt: skip

    def stern_rad(self, state) -> float:
        """The stern-plane command [rad] at ``state`` (a :class:`VehicleState`)."""
        w, q = state.nu_water[2], state.nu[4]  # heave through the water
        x = np.array([w, q, state.euler_rad[1], state.position_ned_m[2] - self.depth_m])
        return float(self.law(state.time_s, x))

    def describe(self) -> dict:
        """The split as the record's metadata says it."""
        return {"depth_m": self.depth_m, "law": "NHSF diving", "speed_m_s": self.speed_m_s}
