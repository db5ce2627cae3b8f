"""The tasks a vehicle is given: a yaw schedule (steering) or a path (Serret-Frenet).

A task is what the onboard laws (and the ground-station vehicle flying a scenario's task)
steer towards; the laws that turn a path into a desired yaw live in
:mod:`controllers.guidance`. Each task is called once per control step as
``guidance(k, t_s, state)`` and returns a
:class:`GuidanceStep`: the desired yaw, the desired yaw rate (for the turn feedforward),
the depth error for the depth controller (``None``: no depth reference) and the values of
its own record channels (:attr:`channels`, in order).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from auvsim.errors import ConfigError
from auvsim.physics.simulator import VehicleState
from controllers.guidance import PathFollower
from controllers.paths import ReferencePath

#: Path-frame errors x_b/r, y_b/r (eq. 10) and z - z_D [m]; "error" in the name puts them
#: under the rerun sink's ``plots/path_error_m``.
ERROR_CHANNELS = ("x_error_m", "y_error_m", "z_error_m")
#: Virtual-target position channels, as :data:`telemetry.rerun.sink.TARGET` (NED [m]).
TARGET_CHANNELS = ("target_north_m", "target_east_m", "target_down_m")
#: Desired-path polyline channels, as :data:`telemetry.rerun.sink.PATH` (NED [m]). The
#: path sampled uniformly in s over its used range, one point per row: a polyline for
#: viewers, not a function of time (the point the vehicle chases at time t is ``target_*``).
PATH_CHANNELS = ("path_x_m", "path_y_m", "path_z_m")


class GuidanceStep(NamedTuple):
    """One guidance output: references [rad, rad/s, m] and the guidance's channel values
    (a named tuple: one is built every control step)."""

    yaw_desired_rad: float
    yaw_rate_desired_rad_s: float
    depth_error_m: float | None
    values: tuple[float, ...]


class YawSchedule:
    """Steering (paper §5.1): the desired yaw is a given function of time, psi_d(t) [rad]."""

    kind = "steering"
    channels: tuple[str, ...] = ()
    finished = False

    def __init__(self, yaw_desired_rad: Callable[[float], float]):
        self.yaw_desired_rad = yaw_desired_rad

    def start(self, n_rows: int, reach_m: float) -> dict:
        """Prepare a run of ``n_rows`` control steps; returns record metadata."""
        return {}

    def initial_yaw_rad(self) -> float:
        return 0.0

    def __call__(self, k: int, t_s: float, state: VehicleState) -> GuidanceStep:
        return GuidanceStep(float(self.yaw_desired_rad(t_s)), 0.0, None, ())


def path_preview(path: ReferencePath, n: int, s0: float, reach_m: float) -> np.ndarray:
    """``(n, 3)`` points of ``path`` uniform in s: its used range, or, for an unbounded
    path, ``[s0, s0 + reach]`` with the reach in parameter units at ``s0``."""
    if path.s_range is not None:
        lo, hi = path.s_range
    else:
        lo, hi = s0, s0 + reach_m / max(path.point(s0).planar_speed, 1e-9)
    return np.atleast_2d(path.position(np.linspace(lo, hi, max(2, n))))


class PathGuidance:
    """Path following (paper §2.2, §3.3): the virtual target s_r (update law 27, integrated
    by :class:`controllers.guidance.PathFollower`), heading psi_d (eq. 26), depth z_D(s_r).

    ``finished`` turns true once ``s_r`` passes the end of the path's used range (when
    ``stop_at_path_end``). ``integral_gain`` > 0 makes it integral line-of-sight
    (:class:`controllers.guidance.PathFollower`).
    """

    kind = "path_following"
    channels = (*ERROR_CHANNELS, "s_r", "s_dot_m_s", "path_angle_rad", *TARGET_CHANNELS,
                *PATH_CHANNELS)  # fmt: skip

    def __init__(self, path: ReferencePath, lookahead_m: float, s0: float = 0.0,
                 stop_at_path_end: bool = True, integral_gain: float = 0.0):  # fmt: skip
        try:
            self.follower = PathFollower(path, lookahead_m, s0, integral_gain)
        except ValueError as exc:  # GuidanceError names the field
            raise ConfigError(str(exc)) from exc
        self.path = path
        self.stop_at_path_end = stop_at_path_end
        self._preview = np.zeros((1, 3))

    @property
    def finished(self) -> bool:
        return self.stop_at_path_end and self.follower.at_end

    def start(self, n_rows: int, reach_m: float) -> dict:
        self._preview = path_preview(self.path, n_rows, self.follower.s_r, reach_m)
        meta = {"path": repr(self.path), "lookahead_m": self.follower.lookahead_m,
                "s0": self.follower.s_r}  # fmt: skip
        if self.follower.integral_gain > 0:
            meta["los_integral_gain"] = self.follower.integral_gain
        return meta

    def initial_yaw_rad(self) -> float:
        """The path angle at the initial target [rad]."""
        return self.path.point(self.follower.s_r).psi_r_rad

    def __call__(self, k: int, t_s: float, state: VehicleState) -> GuidanceStep:
        g = self.follower(t_s, state.position_ned_m, state.nu[0], state.nu[1])
        values = (
            g.x_err_m, g.y_err_m, g.z_err_m, g.s_r, g.s_dot_m_s, g.psi_r_rad,
            *g.target_ned_m.tolist(), *self._preview[min(k, len(self._preview) - 1)].tolist(),
        )  # fmt: skip
        return GuidanceStep(g.psi_d_rad, g.curvature_1_m * g.s_dot_m_s, g.z_err_m, values)
