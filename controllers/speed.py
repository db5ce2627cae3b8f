"""Surge-speed hold: trim thrust plus proportional correction."""

from __future__ import annotations


class SpeedHold:
    """``thrust = trim + gain (u_d - u)``, clipped to the thruster range.

    Parameters
    ----------
    speed_m_s : float
        Desired surge speed u_d [m/s].
    trim_thrust_n : float
        Thrust that holds u_d in straight flight [N].
    gain_n_per_m_s : float
        Proportional gain [N / (m/s)].
    thrust_range_n : tuple of float
        (min, max) thrust [N].
    """

    def __init__(
        self,
        speed_m_s: float,
        trim_thrust_n: float,
        gain_n_per_m_s: float = 500.0,
        thrust_range_n: tuple[float, float] = (-500.0, 1500.0),
    ):
        self.speed_m_s = float(speed_m_s)
        self.trim_thrust_n = float(trim_thrust_n)
        self.gain_n_per_m_s = float(gain_n_per_m_s)
        self.thrust_range_n = thrust_range_n

    def __call__(self, t_s: float, surge_m_s: float) -> float:
        thrust = self.trim_thrust_n + self.gain_n_per_m_s * (self.speed_m_s - surge_m_s)
        low, high = self.thrust_range_n
        return max(low, min(high, thrust))

    def reset(self) -> None:
        pass
