"""Reference paths for Serret–Frenet path following (paper §2.2, §5.2; docs/design.md §5).

A :class:`ReferencePath` maps a path parameter ``s`` to a point ``p(s) = (x, y, z)`` in the NED
world frame [m] (x north, y east, z down). From its first and second derivatives it gives:

* the path angle ``psi_r(s) = atan2(y'(s), x'(s))`` [rad] (paper §5.2), NED heading
  convention (0 = north, +pi/2 = east);
* ``path_angle_rate(s) = dpsi_r/ds`` [rad per unit of s];
* ``planar_speed(s) = |(x'(s), y'(s))|``: horizontal arc length per unit of s [m per unit];
* ``curvature(s) = dpsi_r/dsigma`` [1/m], signed, per unit of *horizontal arc length*
  ``sigma``: positive when the path turns clockwise seen from above (towards starboard, as
  ``psi_r`` grows). This is the ``p_c`` of paper eq. (10), which assumes an arc-length
  parameter. For an arc-length parametrised path (straight, circle) ``curvature`` equals
  ``path_angle_rate``; for a general polynomial or user path it does not, and the guidance
  (:mod:`controllers.guidance`) converts the arc-length rate of update law (27) into a
  parameter rate with ``planar_speed``;
* depth data for the 3-D path: ``depth(s) = z(s)`` [m, down], ``depth_slope(s) = z'(s)``,
  and the flight-path angle ``gamma(s) = atan2(-z'(s), planar_speed(s))`` [rad], positive
  when the path climbs (z decreasing).

Kinds: :class:`StraightPath`, :class:`PolynomialPath` (the paper's "spline"),
:class:`CirclePath`, and :class:`ExpressionPath` (user strings such as ``"100*cos(0.01*s)"``,
parsed without ``eval`` by :mod:`controllers.path_expressions`, differentiated symbolically
with sympy and lambdified to numpy once). :func:`path_from_spec` builds any of them from a
plain mapping (e.g. a TOML table).

Every path has a *used range* ``s_range = (s_min, s_max)`` of the parameter. Paths whose
tangent could vanish (polynomial, user) are checked on a dense grid over that range, with a
local refinement at every grid minimum of the tangent, and a degenerate path raises
:class:`PathError` saying where. Nothing here imports :mod:`auvsim`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import sympy
from numpy.polynomial import polynomial as npoly
from scipy.optimize import minimize_scalar

from controllers.path_expressions import PathError, S, parse_path_expression

__all__ = [
    "PAPER_SPLINE_S_RANGE",
    "PAPER_SPLINE_X_COEFFS",
    "PAPER_SPLINE_Y_COEFFS",
    "PAPER_STRAIGHT_ANGLE_RAD",
    "CirclePath",
    "ExpressionPath",
    "PathError",
    "PathPoint",
    "PolynomialPath",
    "ReferencePath",
    "StraightPath",
    "closest_parameter",
    "paper_circle_path",
    "paper_spline_path",
    "paper_straight_path",
    "path_from_spec",
]


@dataclass(frozen=True)
class PathPoint:
    """Everything the guidance needs at one parameter value.

    Attributes
    ----------
    s : float
        Path parameter.
    position_ned_m : numpy.ndarray
        ``(x, y, z)`` in NED [m].
    psi_r_rad : float
        Path angle ``atan2(y', x')`` [rad], in (-pi, pi].
    path_angle_rate : float
        ``dpsi_r/ds`` [rad per unit of s].
    curvature_1_m : float
        Signed horizontal curvature ``dpsi_r/dsigma`` [1/m] (paper's ``p_c``).
    planar_speed : float
        ``|(x', y')|`` [m of horizontal arc per unit of s].
    depth_slope : float
        ``z'(s)`` [m per unit of s].
    flight_path_angle_rad : float
        ``atan2(-z', planar_speed)`` [rad], positive climbing.
    """

    s: float
    position_ned_m: np.ndarray
    psi_r_rad: float
    path_angle_rate: float
    curvature_1_m: float
    planar_speed: float
    depth_slope: float
    flight_path_angle_rad: float


def _as_array(s) -> tuple[np.ndarray, bool]:
    arr = np.asarray(s, dtype=float)
    return np.atleast_1d(arr), arr.ndim == 0


def _check_range(s_range, field: str) -> tuple[float, float] | None:
    if s_range is None:
        return None
    try:
        lo, hi = (float(v) for v in s_range)
    except (TypeError, ValueError):
        raise PathError(f"{field}: expected a pair (s_min, s_max), got {s_range!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        raise PathError(f"{field} = ({lo}, {hi}): expected finite s_min < s_max")
    return lo, hi


class ReferencePath(ABC):
    """A parametric path ``s -> (x, y, z)`` in NED [m]; see the module docstring.

    Subclasses implement :meth:`_derivatives`. Every public method takes a scalar or an
    array of ``s`` and returns the same shape (``(..., 3)`` for positions).

    Parameters
    ----------
    s_range : (float, float) or None
        Used range of the parameter. ``None`` means unbounded (only for paths whose tangent
        cannot vanish, e.g. straight line and circle).
    field : str
        Name of this path in error messages (``"path"``, ``"scenario.path"``, ...).
    """

    #: Relative tolerance on ``|tangent| / max |tangent|`` below which a path is degenerate.
    DEGENERATE_RTOL = 1e-6

    def __init__(self, s_range=None, field: str = "path"):
        self.field = field
        self.s_range = _check_range(s_range, f"{field}.s_range")

    @abstractmethod
    def _derivatives(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(p, p', p'')`` at a 1-D array ``s``, each of shape ``(3, len(s))``."""

    # -- public evaluation ---------------------------------------------------------------
    def position(self, s) -> np.ndarray:
        """``(x, y, z)`` NED [m], shape ``(3,)`` for scalar ``s`` else ``(n, 3)``."""
        arr, scalar = _as_array(s)
        p = self._derivatives(arr)[0].T
        return p[0] if scalar else p

    def tangent(self, s) -> np.ndarray:
        """``dp/ds`` [m per unit of s], shape as :meth:`position`."""
        arr, scalar = _as_array(s)
        d = self._derivatives(arr)[1].T
        return d[0] if scalar else d

    def _planar(self, s):
        arr, scalar = _as_array(s)
        _, d1, d2 = self._derivatives(arr)
        return scalar, d1, d2

    @staticmethod
    def _out(values: np.ndarray, scalar: bool):
        return float(values[0]) if scalar else values

    def path_angle(self, s):
        """``psi_r = atan2(y', x')`` [rad] in (-pi, pi]."""
        scalar, d1, _ = self._planar(s)
        return self._out(np.arctan2(d1[1], d1[0]), scalar)

    def planar_speed(self, s):
        """``|(x', y')|``: horizontal arc length per unit of s."""
        scalar, d1, _ = self._planar(s)
        return self._out(np.hypot(d1[0], d1[1]), scalar)

    def path_angle_rate(self, s):
        """``dpsi_r/ds = (x' y'' - y' x'') / (x'^2 + y'^2)`` [rad per unit of s]."""
        scalar, d1, d2 = self._planar(s)
        return self._out((d1[0] * d2[1] - d1[1] * d2[0]) / (d1[0] ** 2 + d1[1] ** 2), scalar)

    def curvature(self, s):
        """Signed horizontal curvature ``dpsi_r/dsigma`` [1/m] (paper's ``p_c``)."""
        scalar, d1, d2 = self._planar(s)
        speed2 = d1[0] ** 2 + d1[1] ** 2
        return self._out((d1[0] * d2[1] - d1[1] * d2[0]) / speed2**1.5, scalar)

    def depth(self, s):
        """``z(s)`` [m, positive down]."""
        arr, scalar = _as_array(s)
        return self._out(self._derivatives(arr)[0][2], scalar)

    def depth_slope(self, s):
        """``z'(s)`` [m per unit of s]."""
        scalar, d1, _ = self._planar(s)
        return self._out(d1[2], scalar)

    def flight_path_angle(self, s):
        """``gamma = atan2(-z', |(x', y')|)`` [rad], positive when the path climbs."""
        scalar, d1, _ = self._planar(s)
        return self._out(np.arctan2(-d1[2], np.hypot(d1[0], d1[1])), scalar)

    def _scalar_derivatives(self, s: float):
        """``(p, p', p'')`` at one scalar ``s`` as three length-3 sequences of floats.

        Subclasses may override this with a pure-Python fast path (used by :meth:`point`,
        i.e. once per control step).
        """
        p, d1, d2 = self._derivatives(np.array([s]))
        return p[:, 0], d1[:, 0].tolist(), d2[:, 0].tolist()

    def point(self, s: float) -> PathPoint:
        """All the path data at one scalar ``s`` (one derivative evaluation)."""
        p, d1, d2 = self._scalar_derivatives(float(s))
        dx, dy, dz = d1
        ddx, ddy = d2[0], d2[1]
        speed2 = dx * dx + dy * dy
        speed = math.sqrt(speed2)
        cross = dx * ddy - dy * ddx
        rate = cross / speed2 if speed2 > 0 else math.nan
        return PathPoint(
            s=float(s),
            position_ned_m=np.array(p, dtype=float),
            psi_r_rad=math.atan2(dy, dx),
            path_angle_rate=rate,
            curvature_1_m=rate / speed if speed2 > 0 else math.nan,
            planar_speed=speed,
            depth_slope=dz,
            flight_path_angle_rad=math.atan2(-dz, speed),
        )

    # -- validation ----------------------------------------------------------------------
    def validate(self, s_range=None, n_grid: int = 20001) -> None:
        """Check the path is finite and has a non-zero planar tangent on its used range.

        Parameters
        ----------
        s_range : (float, float), optional
            Range to check; defaults to :attr:`s_range`.
        n_grid : int
            Grid points. Every local minimum of ``|(x', y')|`` on the grid is refined with a
            bounded scalar minimisation between its neighbours, so a zero between grid
            points is still found.

        Raises
        ------
        PathError
            A coordinate or derivative is not finite (``"path.x: not finite at s = ..."``),
            or the tangent vanishes (``"path: degenerate ... near s = ..."``), i.e.
            ``|tangent| < DEGENERATE_RTOL * max |tangent|``.
        """
        rng = _check_range(s_range, f"{self.field}.s_range") if s_range else self.s_range
        if rng is None:
            raise PathError(f"{self.field}.s_range: needed to validate this path, got None")
        lo, hi = rng
        grid = np.linspace(lo, hi, int(n_grid))
        with np.errstate(all="ignore"):
            p, d1, d2 = self._derivatives(grid)
        for k, axis in enumerate("xyz"):
            for what, arr in (("", p), ("first derivative of ", d1), ("second derivative of ", d2)):
                bad = ~np.isfinite(arr[k])
                if bad.any():
                    s_bad = grid[np.argmax(bad)]
                    raise PathError(
                        f"{self.field}.{axis}: {what}{axis}(s) is not finite at s = {s_bad:.6g} "
                        f"(used range s in [{lo:.6g}, {hi:.6g}])"
                    )
        speed = np.hypot(d1[0], d1[1])
        scale = float(speed.max())
        tol = self.DEGENERATE_RTOL * scale if scale > 0 else math.inf
        worst_s, worst = float(grid[np.argmin(speed)]), float(speed.min())
        if worst >= tol:
            # refine every grid-local minimum below 1 % of the scale
            interior = np.flatnonzero(
                (speed[1:-1] <= speed[:-2]) & (speed[1:-1] <= speed[2:])
                & (speed[1:-1] < 0.01 * scale)
            ) + 1  # fmt: skip
            for i in interior:
                res = minimize_scalar(
                    lambda t: float(np.hypot(*self._derivatives(np.array([t]))[1][:2, 0])),
                    bounds=(grid[i - 1], grid[i + 1]),
                    method="bounded",
                    options={"xatol": 1e-12 * max(1.0, abs(hi - lo))},
                )
                if res.fun < worst:
                    worst_s, worst = float(res.x), float(res.fun)
        if worst < tol:
            raise PathError(
                f"{self.field}: degenerate path, the planar tangent (x'(s), y'(s)) vanishes "
                f"near s = {worst_s:.6g} (|tangent| = {worst:.3g}, max {scale:.3g}) in the "
                f"used range s in [{lo:.6g}, {hi:.6g}]; the path angle psi_r is undefined there"
            )

    def __repr__(self) -> str:
        return f"{type(self).__name__}(s_range={self.s_range})"


# ---------------------------------------------------------------------------------------
class StraightPath(ReferencePath):
    """``p(s) = start + s (cos a, sin a, 0)``; ``s`` is arc length [m].

    Parameters
    ----------
    angle_rad : float
        Path angle ``psi_r`` [rad] (NED: 0 = north).
    start_ned_m : sequence of 2 or 3 floats
        Point at ``s = 0`` [m]; depth 0 if only (x, y) is given.
    s_range : (float, float), optional
        Used range [m].
    """

    def __init__(self, angle_rad: float, start_ned_m=(0.0, 0.0, 0.0), s_range=None, field="path"):
        super().__init__(s_range, field)
        if not math.isfinite(angle_rad):
            raise PathError(f"{field}.angle_rad = {angle_rad}: expected a finite angle")
        start = np.asarray(start_ned_m, dtype=float).ravel()
        if start.size == 2:
            start = np.append(start, 0.0)
        if start.size != 3 or not np.all(np.isfinite(start)):
            raise PathError(
                f"{field}.start_ned_m = {start_ned_m!r}: expected 2 or 3 finite numbers"
            )
        self.angle_rad = float(angle_rad)
        self.start_ned_m = start
        self._dir = np.array([math.cos(angle_rad), math.sin(angle_rad), 0.0])

    def _derivatives(self, s):
        p = self.start_ned_m[:, None] + self._dir[:, None] * s[None, :]
        d1 = np.repeat(self._dir[:, None], s.size, axis=1)
        return p, d1, np.zeros_like(p)


class PolynomialPath(ReferencePath):
    """Polynomial ("spline") path of paper §5.2.2: ``x = sum c_k s^k``, ``y = sum d_k s^k``.

    Parameters
    ----------
    x_coeffs, y_coeffs : sequence of float
        Coefficients in ascending order ``(c_0, c_1, ..., c_m)`` [m per unit^k].
    z_coeffs : sequence of float or float
        Depth polynomial, or a constant depth [m].
    s_range : (float, float)
        Used range of ``s`` (required: validated on construction).
    """

    def __init__(self, x_coeffs, y_coeffs, z_coeffs=(0.0,), s_range=(0.0, 1.0), field="path"):
        super().__init__(s_range, field)
        if self.s_range is None:
            raise PathError(f"{field}.s_range: required for a polynomial path")
        self.coeffs = []
        for axis, c in zip("xyz", (x_coeffs, y_coeffs, z_coeffs), strict=True):
            arr = np.atleast_1d(np.asarray(c, dtype=float))
            if arr.ndim != 1 or arr.size == 0 or not np.all(np.isfinite(arr)):
                raise PathError(f"{field}.{axis}: expected a non-empty list of finite coefficients")
            self.coeffs.append(arr)
        self._d1 = [npoly.polyder(c) if c.size > 1 else np.zeros(1) for c in self.coeffs]
        self._d2 = [npoly.polyder(c) if c.size > 1 else np.zeros(1) for c in self._d1]
        self._lists = [[c.tolist() for c in group] for group in (self.coeffs, self._d1, self._d2)]
        self.validate()

    @staticmethod
    def _horner(coeffs: list[float], s: float) -> float:
        acc = 0.0
        for c in reversed(coeffs):
            acc = acc * s + c
        return acc

    def _scalar_derivatives(self, s: float):
        h = self._horner
        return (
            [h(c, s) for c in self._lists[0]],
            [h(c, s) for c in self._lists[1]],
            [h(c, s) for c in self._lists[2]],
        )

    def _derivatives(self, s):
        p = np.array([npoly.polyval(s, c) for c in self.coeffs])
        d1 = np.array([npoly.polyval(s, c) for c in self._d1])
        d2 = np.array([npoly.polyval(s, c) for c in self._d2])
        return p, np.broadcast_to(d1, p.shape), np.broadcast_to(d2, p.shape)


class CirclePath(ReferencePath):
    """``x = cx + R cos(w s + phi)``, ``y = cy + R sin(w s + phi)``, ``z = depth``.

    With the default ``w = 1/R``, ``s`` is arc length and the circle is flown clockwise
    seen from above (north to east; curvature ``+1/R``). The paper's circle (§5.2.3) is
    ``R = 100``, ``w = 0.01``, depth 30 m. A negative ``w`` flies it anticlockwise
    (curvature ``-1/R``).

    Parameters
    ----------
    radius_m : float
        R > 0 [m].
    depth_m : float
        Constant depth z [m, down].
    center_ned_m : (float, float)
        Centre (cx, cy) [m].
    angular_rate_rad : float, optional
        w [rad per unit of s], non-zero; default ``1/R``.
    phase_rad : float
        phi [rad].
    s_range : (float, float), optional
        Used range.
    """

    def __init__(
        self,
        radius_m: float,
        depth_m: float = 0.0,
        center_ned_m=(0.0, 0.0),
        angular_rate_rad: float | None = None,
        phase_rad: float = 0.0,
        s_range=None,
        field: str = "path",
    ):
        super().__init__(s_range, field)
        if not (math.isfinite(radius_m) and radius_m > 0):
            raise PathError(f"{field}.radius_m = {radius_m}: expected a finite value > 0")
        w = 1.0 / radius_m if angular_rate_rad is None else float(angular_rate_rad)
        if not (math.isfinite(w) and w != 0):
            raise PathError(f"{field}.angular_rate_rad = {w}: expected finite and non-zero")
        if not math.isfinite(depth_m):
            raise PathError(f"{field}.depth_m = {depth_m}: expected a finite depth")
        self.radius_m = float(radius_m)
        self.depth_m = float(depth_m)
        center = np.asarray(center_ned_m, dtype=float).ravel()
        if center.size != 2 or not np.all(np.isfinite(center)):
            raise PathError(f"{field}.center_ned_m = {center_ned_m!r}: expected 2 finite numbers")
        self.center_ned_m = center
        self._center = (float(center[0]), float(center[1]))
        self.angular_rate_rad = w
        self.phase_rad = float(phase_rad)

    def _scalar_derivatives(self, s: float):
        a = self.angular_rate_rad * s + self.phase_rad
        R, w = self.radius_m, self.angular_rate_rad
        c, sn = math.cos(a), math.sin(a)
        cx, cy = self._center
        return (
            [cx + R * c, cy + R * sn, self.depth_m],
            [-R * w * sn, R * w * c, 0.0],
            [-R * w * w * c, -R * w * w * sn, 0.0],
        )

    def _derivatives(self, s):
        a = self.angular_rate_rad * s + self.phase_rad
        R, w = self.radius_m, self.angular_rate_rad
        c, sn = np.cos(a), np.sin(a)
        zeros = np.zeros_like(s)
        cx, cy = self.center_ned_m
        p = np.array([cx + R * c, cy + R * sn, zeros + self.depth_m])
        d1 = np.array([-R * w * sn, R * w * c, zeros])
        d2 = np.array([-R * w * w * c, -R * w * w * sn, zeros])
        return p, d1, d2


class ExpressionPath(ReferencePath):
    """A user path ``x(s), y(s), z(s)`` given as expression strings (sympy).

    The derivatives are taken symbolically and the nine functions ``p, p', p''`` are
    lambdified to numpy once, at construction. The path is validated on ``s_range``.

    Parameters
    ----------
    x, y : str
        Expressions in ``s``, e.g. ``"100*cos(0.01*s)"``.
    z : str or float
        Depth expression [m, down]; default ``"0"``.
    s_range : (float, float)
        Used range of s (required).
    field : str
        Prefix for error messages; the coordinates are ``field.x``, ``field.y``, ``field.z``.

    Attributes
    ----------
    expressions : tuple of sympy.Expr
        The parsed ``(x, y, z)``.
    """

    def __init__(self, x, y, z="0", s_range=(0.0, 1000.0), field: str = "path"):
        super().__init__(s_range, field)
        if self.s_range is None:
            raise PathError(f"{field}.s_range: required for a user path")
        exprs = tuple(
            parse_path_expression(text, f"{field}.{axis}")
            for axis, text in zip("xyz", (x, y, z), strict=True)
        )
        self.expressions = exprs
        d1 = [sympy.diff(e, S) for e in exprs]
        d2 = [sympy.diff(e, S) for e in d1]
        self._funcs = sympy.lambdify(S, [*exprs, *d1, *d2], modules="numpy")
        self.validate()

    def _derivatives(self, s):
        with np.errstate(invalid="ignore", divide="ignore"):
            vals = self._funcs(s)
        out = np.empty((9, s.size))
        for i, v in enumerate(vals):
            out[i] = np.broadcast_to(np.asarray(v, dtype=float), s.shape)
        return out[0:3], out[3:6], out[6:9]

    def __repr__(self) -> str:
        x, y, z = (str(e) for e in self.expressions)
        return f"ExpressionPath(x={x!r}, y={y!r}, z={z!r}, s_range={self.s_range})"


# ---------------------------------------------------------------------------------------
def closest_parameter(
    path: ReferencePath, position_ned_m, s_range=None, n_grid: int = 2001
) -> float:
    """Parameter of the path point horizontally closest to ``position_ned_m``.

    A grid search over ``s_range`` (default the path's used range) refined by a bounded
    scalar minimisation; useful to start the virtual target next to the vehicle.
    """
    rng = _check_range(s_range, f"{path.field}.s_range") if s_range else path.s_range
    if rng is None:
        raise PathError(f"{path.field}.s_range: needed to search for the closest point")
    target = np.asarray(position_ned_m, dtype=float).ravel()[:2]
    grid = np.linspace(rng[0], rng[1], int(n_grid))
    d2 = ((path.position(grid)[:, :2] - target) ** 2).sum(axis=1)
    i = int(np.argmin(d2))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    res = minimize_scalar(
        lambda t: float(((path.position(t)[:2] - target) ** 2).sum()),
        bounds=(lo, hi),
        method="bounded",
    )
    return float(res.x) if res.fun <= d2[i] else float(grid[i])


# ---------------------------------------------------------------------------------------
# The paper's three paths (§5.2). Choices the paper does not print are documented here.

#: Straight path angle. The paper (§5.2.1) gives x_D = s cos(psi_r), y_D = s sin(psi_r) from
#: the origin but not the angle; we choose 45° (north-east), so the start (-30, 30) lies
#: 42.4 m to starboard of the line (y_b/r = +42.4 m). An assumption, not the paper's number.
PAPER_STRAIGHT_ANGLE_RAD = math.pi / 4

#: Spline path (paper §5.2.2; its Table 3 with c_k, d_k is missing, so these are ours):
#: ``x = s``, ``y = s - 0.0075 s^2 + 1.25e-5 s^3 = 1.25e-5 s (s - 200)(s - 400)`` for s in
#: [0, 400] m: an S-curve from (0, 0) to (400, 0), starting at 45° (north-east), crossing
#: the x-axis at s = 200 heading -26.6°, with lateral excursions of +-38.5 m (at s = 84.5 and
#: 315.5). Its radius of curvature is >= 103 m everywhere (max |p_c| = 9.7e-3 1/m near
#: s = 60 and s = 340), several times INFANTE's turning radius at 2 m/s (~40 m at 0.1 rad of
#: rudder on the paper's linear model), and the start (20, -10) is 22.4 m from the path's
#: first point.
PAPER_SPLINE_X_COEFFS = (0.0, 1.0)
PAPER_SPLINE_Y_COEFFS = (0.0, 1.0, -0.0075, 1.25e-5)
PAPER_SPLINE_S_RANGE = (0.0, 400.0)


def paper_straight_path(angle_rad: float = PAPER_STRAIGHT_ANGLE_RAD, depth_m: float = 0.0):
    """Paper §5.2.1: straight line through the origin at ``angle_rad``, s >= 0 [m]."""
    return StraightPath(angle_rad, (0.0, 0.0, depth_m), s_range=(0.0, 2000.0))


def paper_spline_path(depth_m: float = 0.0) -> PolynomialPath:
    """Paper §5.2.2 with our coefficients (:data:`PAPER_SPLINE_Y_COEFFS`)."""
    return PolynomialPath(
        PAPER_SPLINE_X_COEFFS, PAPER_SPLINE_Y_COEFFS, (depth_m,), s_range=PAPER_SPLINE_S_RANGE
    )


def paper_circle_path() -> CirclePath:
    """Paper §5.2.3: ``x = 100 cos(0.01 s)``, ``y = 100 sin(0.01 s)``, ``z = 30`` m."""
    return CirclePath(100.0, depth_m=30.0, angular_rate_rad=0.01, s_range=(0.0, 2000 * math.pi))


# ---------------------------------------------------------------------------------------
def _get(spec: Mapping, key: str, field: str, default=None, required=False):
    if key in spec:
        return spec[key]
    if required:
        raise PathError(f"{field}.{key}: missing")
    return default


def _number(value, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise PathError(f"{field} = {value!r}: expected a number")
    return float(value)


def _numbers(value, field: str) -> list[float]:
    if isinstance(value, int | float) and not isinstance(value, bool):
        return [float(value)]
    if not isinstance(value, Sequence) or isinstance(value, str):
        raise PathError(f"{field} = {value!r}: expected a list of numbers")
    return [_number(v, f"{field}[{i}]") for i, v in enumerate(value)]


_KINDS = ("straight", "spline", "circle", "expression")


def path_from_spec(spec: Mapping, field: str = "path") -> ReferencePath:
    """Build a path from a plain mapping (a TOML table), naming ``field.key`` in errors.

    Recognised forms (angles in degrees at this user edge, lengths in m)::

        {kind = "straight", angle_deg = 45, start_ned_m = [0, 0, 0], s_range = [0, 2000]}
        {kind = "spline", x = [c0, c1, ...], y = [d0, d1, ...], z = [z0, ...] or z0,
         s_range = [0, 400]}
        {kind = "circle", radius_m = 100, depth_m = 30, center_ned_m = [0, 0],
         angular_rate_rad = 0.01, phase_deg = 0, s_range = [0, 6283]}
        {kind = "expression", x = "100*cos(0.01*s)", y = "100*sin(0.01*s)", z = "30",
         s_range = [0, 6283]}
    """
    if not isinstance(spec, Mapping):
        raise PathError(f"{field}: expected a table, got {type(spec).__name__}")
    kind = _get(spec, "kind", field, required=True)
    if kind not in _KINDS:
        raise PathError(f"{field}.kind = {kind!r}: expected one of {list(_KINDS)}")
    s_range = _get(spec, "s_range", field)
    if s_range is not None:
        s_range = _numbers(s_range, f"{field}.s_range")
    if kind == "straight":
        angle = _number(_get(spec, "angle_deg", field, required=True), f"{field}.angle_deg")
        start = _numbers(_get(spec, "start_ned_m", field, [0.0, 0.0, 0.0]), f"{field}.start_ned_m")
        return StraightPath(math.radians(angle), start, s_range=s_range, field=field)
    if kind == "spline":
        x = _numbers(_get(spec, "x", field, required=True), f"{field}.x")
        y = _numbers(_get(spec, "y", field, required=True), f"{field}.y")
        z = _numbers(_get(spec, "z", field, [0.0]), f"{field}.z")
        if s_range is None:
            raise PathError(f"{field}.s_range: missing (required for a spline path)")
        return PolynomialPath(x, y, z, s_range=s_range, field=field)
    if kind == "circle":
        radius = _number(_get(spec, "radius_m", field, required=True), f"{field}.radius_m")
        depth = _number(_get(spec, "depth_m", field, 0.0), f"{field}.depth_m")
        center = _numbers(_get(spec, "center_ned_m", field, [0.0, 0.0]), f"{field}.center_ned_m")
        rate = _get(spec, "angular_rate_rad", field)
        rate = None if rate is None else _number(rate, f"{field}.angular_rate_rad")
        phase = math.radians(_number(_get(spec, "phase_deg", field, 0.0), f"{field}.phase_deg"))
        return CirclePath(radius, depth, center, rate, phase, s_range=s_range, field=field)
    x = _get(spec, "x", field, required=True)
    y = _get(spec, "y", field, required=True)
    z = _get(spec, "z", field, "0")
    if s_range is None:
        raise PathError(f"{field}.s_range: missing (required for an expression path)")
    return ExpressionPath(x, y, z, s_range=s_range, field=field)
