"""A smooth path through waypoints, for the Serret–Frenet guidance of a MAVLink mission.

Imports nothing from :mod:`auvsim`. :class:`WaypointPath` passes through every waypoint
(NED [m]) in order. The parameter ``s`` is the cumulative 3-D chord length between the
waypoints [m]; the knot of waypoint k is :attr:`WaypointPath.knots_m` ``[k]``.

* Horizontal: a cubic spline of (x(s), y(s)) (``scipy.interpolate.CubicSpline``),
  ``C^2`` so that curvature -- and the guidance heading of eq. (26) -- has no jumps at the
  waypoints (straight legs would turn the desired heading by the whole corner angle in one
  step). The start is clamped to ``start_heading_rad`` when given (the vehicle's heading
  when the mission starts), the end is natural (zero second derivative).
* Depth: a monotone piecewise-cubic (PCHIP) z(s), so the depth never overshoots between
  waypoints: it stays within the depths of the two waypoints of each leg.

Two consecutive waypoints closer than ``min_leg_m`` raise :class:`PathError`; so does a
spline whose planar tangent vanishes (e.g. two waypoints one above the other), found by
:meth:`controllers.paths.ReferencePath.validate`.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import CubicSpline, PchipInterpolator

from controllers.paths import PathError, ReferencePath

__all__ = ["WaypointPath"]


class WaypointPath(ReferencePath):
    """See the module docstring.

    Parameters
    ----------
    waypoints_ned_m : array_like, shape (n, 3), n >= 2
        Waypoints in NED [m] (z = depth, positive down).
    start_heading_rad : float, optional
        Tangent direction at the first waypoint [rad, NED yaw], honoured when the first leg
        points ahead of it (within 90 deg; :attr:`start_clamped`): a clamped cubic cannot
        turn back on itself without a cusp, so a first leg behind the heading starts natural
        (the guidance turns the vehicle onto the path). Default: natural end.
    min_leg_m : float
        Smallest allowed distance between consecutive waypoints [m].
    field : str
        Name in error messages.
    """

    def __init__(
        self, waypoints_ned_m, start_heading_rad: float | None = None, min_leg_m: float = 1.0,
        field: str = "mission",
    ):  # fmt: skip
        points = np.asarray(waypoints_ned_m, dtype=float)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) < 2:
            raise PathError(f"{field}: expected at least 2 waypoints of (north, east, down) [m]")
        if not np.all(np.isfinite(points)):
            raise PathError(f"{field}: waypoints must be finite")
        legs = np.linalg.norm(np.diff(points, axis=0), axis=1)
        if np.any(legs < min_leg_m):
            k = int(np.argmax(legs < min_leg_m))
            raise PathError(
                f"{field}: waypoints {k} and {k + 1} are {legs[k]:.3g} m apart "
                f"(< {min_leg_m:g} m): the leg has no direction"
            )
        knots = np.concatenate([[0.0], np.cumsum(legs)])
        super().__init__((0.0, float(knots[-1])), field)
        self.waypoints_ned_m = points
        self.knots_m = knots
        bc = "natural"
        if start_heading_rad is not None:
            d0 = np.array([math.cos(start_heading_rad), math.sin(start_heading_rad)])
            if d0 @ (points[1, :2] - points[0, :2]) > 0:  # else the clamp makes a cusp
                bc = ((1, d0), (2, np.zeros(2)))
        self.start_clamped = bc != "natural"
        self._xy = CubicSpline(knots, points[:, :2], bc_type=bc)
        self._z = PchipInterpolator(knots, points[:, 2])
        self._dxy, self._ddxy = self._xy.derivative(1), self._xy.derivative(2)
        self._dz, self._ddz = self._z.derivative(1), self._z.derivative(2)
        self.validate(n_grid=max(2001, 40 * len(points)))

    def _derivatives(self, s):
        p = np.vstack([self._xy(s).T, self._z(s)[None, :]])
        d1 = np.vstack([self._dxy(s).T, self._dz(s)[None, :]])
        d2 = np.vstack([self._ddxy(s).T, self._ddz(s)[None, :]])
        return p, d1, d2

    def __repr__(self) -> str:
        return f"WaypointPath({len(self.waypoints_ned_m)} waypoints, {self.knots_m[-1]:.1f} m)"
