"""Trim of straight, level flight."""

from __future__ import annotations

from auvsim.physics.vehicle import VehicleParams


def trim_thrust_n(params: VehicleParams, speed_m_s: float) -> float:
    """Thrust that holds ``speed_m_s`` in straight flight (paper eq. 1 with u_dot = 0) [N]."""
    return -params["C_Xuu"] * speed_m_s * abs(speed_m_s)
