"""Serret–Frenet path-following guidance (paper §2.2 eq. 10, §3.3 eqs. 26–27; docs/design.md §5).

Frames and signs. NED world (x north, y east, z down), yaw ``psi`` measured from north
towards east. The Serret–Frenet (path) frame sits at the virtual target ``p(s_r)``; its x
axis is the path tangent (angle ``psi_r``), its y axis points 90° clockwise from it (to
starboard of the path), like body FRD. The error coordinates ``(x_b/r, y_b/r)`` are the
vehicle position relative to the virtual target expressed in the path frame:

    [x_b/r, y_b/r] = R(psi_r)^T [x - x_D(s_r), y - y_D(s_r)],
    R(a) = [[cos a, -sin a], [sin a, cos a]],

so ``y_b/r > 0`` means the vehicle is to starboard (right) of the path. Differentiating
this with ``dpsi_r/dt = p_c * sdot`` gives exactly eq. (10), where ``sdot`` is the speed of
the virtual target along the path (horizontal arc length per second) and ``p_c`` its
curvature per unit arc length.

Guidance (26) and update law (27) with lookahead ``Xi > 0`` make
``V = (x^2 + y^2)/2`` decrease as ``dV/dt = -U (x^2 + y^2) / sqrt(Xi^2 + x^2 + y^2)`` when
the heading follows ``psi_D`` (``U = sqrt(u^2 + v^2)``), for any curvature.

``atan(v/u)`` of eq. (26) is computed as ``atan2(v, u)``: identical for ``u > 0`` (the
paper's case) and defined at ``u = 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.angles import wrap_angle
from controllers.paths import ReferencePath

__all__ = [
    "GuidanceError",
    "GuidanceOutput",
    "PathFollower",
    "check_lookahead",
    "guidance_heading",
    "path_frame_errors",
    "serret_frenet_rates",
    "update_rate",
]


class GuidanceError(ValueError):
    """Bad guidance input (lookahead, time going backwards, ...); names the field."""


def check_lookahead(lookahead_m, field: str = "guidance.lookahead_m") -> float:
    """Return ``Xi`` as a float, or raise :class:`GuidanceError` unless finite and > 0."""
    try:
        value = float(lookahead_m)
    except (TypeError, ValueError):
        raise GuidanceError(f"{field} = {lookahead_m!r}: expected a number > 0 [m]") from None
    if isinstance(lookahead_m, bool) or not (math.isfinite(value) and value > 0):
        raise GuidanceError(f"{field} = {lookahead_m!r}: expected a finite lookahead > 0 [m]")
    return value


def serret_frenet_rates(x_err_m, y_err_m, u_m_s, v_m_s, psi_rb_rad, s_dot_m_s, curvature_1_m):
    """Error kinematics, paper eq. (10).

    ``d/dt [x, y] = R(psi_rb) [u, v] - [sdot, 0] - sdot [[0, -p_c], [p_c, 0]] [x, y]``.

    Parameters
    ----------
    x_err_m, y_err_m : float or array
        Error coordinates ``x_b/r``, ``y_b/r`` [m] (path frame).
    u_m_s, v_m_s : float or array
        Body surge and sway velocity [m/s].
    psi_rb_rad : float or array
        ``psi - psi_r`` [rad].
    s_dot_m_s : float or array
        Speed of the virtual target along the path (horizontal arc length rate) [m/s].
    curvature_1_m : float or array
        Path curvature ``p_c`` at the target [1/m].

    Returns
    -------
    (x_dot, y_dot) : tuple
        [m/s].
    """
    c, s = np.cos(psi_rb_rad), np.sin(psi_rb_rad)
    x_dot = c * u_m_s - s * v_m_s - s_dot_m_s + s_dot_m_s * curvature_1_m * y_err_m
    y_dot = s * u_m_s + c * v_m_s - s_dot_m_s * curvature_1_m * x_err_m
    return x_dot, y_dot


def path_frame_errors(position_ned_m, path_position_ned_m, psi_r_rad):
    """Body-to-path error coordinates ``(x_b/r, y_b/r, z_err)`` [m].

    The horizontal NED offset vehicle minus target is rotated into the path frame
    (``R(psi_r)^T``); the depth error is ``z - z_D`` (positive: vehicle below the path).
    """
    p, q = position_ned_m, path_position_ned_m
    dn, de = float(p[0]) - float(q[0]), float(p[1]) - float(q[1])
    c, s = math.cos(psi_r_rad), math.sin(psi_r_rad)
    dz = float(p[2]) - float(q[2]) if len(p) > 2 else 0.0
    return c * dn + s * de, -s * dn + c * de, dz


def guidance_heading(psi_r_rad, x_err_m, y_err_m, u_m_s, v_m_s, lookahead_m):
    """Desired yaw, paper eq. (26): ``psi_r - atan(v/u) - atan(y / sqrt(Xi^2 + x^2))`` [rad].

    Not wrapped (add :func:`controllers.angles.wrap_angle` where needed). ``lookahead_m`` must
    be > 0.
    """
    xi = check_lookahead(lookahead_m)
    return (
        psi_r_rad
        - np.arctan2(v_m_s, u_m_s)
        - np.arctan(y_err_m / np.sqrt(xi * xi + np.square(x_err_m)))
    )


def update_rate(x_err_m, y_err_m, u_m_s, v_m_s, lookahead_m):
    """Virtual-target speed, paper eq. (27) [m/s of horizontal arc length].

    ``sdot = sqrt(u^2 + v^2) (sqrt(Xi^2 + x^2) + x) / sqrt(Xi^2 + x^2 + y^2)``; always >= 0,
    and ``<= 2 U``.
    """
    xi = check_lookahead(lookahead_m)
    speed = np.hypot(u_m_s, v_m_s)
    root = np.sqrt(xi * xi + np.square(x_err_m))
    return speed * (root + x_err_m) / np.sqrt(xi * xi + np.square(x_err_m) + np.square(y_err_m))


@dataclass(frozen=True)
class GuidanceOutput:
    """One guidance step, for the controllers and the recorder.

    Attributes
    ----------
    psi_d_rad : float
        Desired yaw, eq. (26), wrapped to (-pi, pi] [rad].
    z_d_m : float
        Desired depth ``z_D(s_r)`` [m, down].
    x_err_m, y_err_m, z_err_m : float
        Path-frame errors ``x_b/r``, ``y_b/r`` and ``z - z_D`` [m].
    s_r : float
        Path parameter of the virtual target used for this output.
    s_dot_m_s : float
        Virtual-target arc-length speed, eq. (27) [m/s].
    psi_r_rad : float
        Path angle at ``s_r`` [rad].
    curvature_1_m : float
        Path curvature ``p_c(s_r)`` [1/m].
    target_ned_m : numpy.ndarray
        Virtual-target position ``p(s_r)``, NED [m].
    """

    psi_d_rad: float
    z_d_m: float
    x_err_m: float
    y_err_m: float
    z_err_m: float
    s_r: float
    s_dot_m_s: float
    psi_r_rad: float
    curvature_1_m: float
    target_ned_m: np.ndarray


class PathFollower:
    """The virtual target ``s_r`` and the guidance law around it.

    Integration scheme (documented contract): explicit Euler on the control steps with the
    rate held from the previous step. A call at time ``t_k`` first advances

        s_r(t_k) = s_r(t_{k-1}) + (t_k - t_{k-1}) * sdot(t_{k-1}) / planar_speed(s_r(t_{k-1})),

    (``sdot`` from eq. 27 is an arc-length rate; dividing by ``|(x', y')|`` turns it into a
    parameter rate, exact for any parametrisation), then evaluates the path at the new
    ``s_r``, the errors, eq. (26) and eq. (27) for the next step. The first call after
    construction or :meth:`reset` does not move ``s_r``. The update law is itself a feedback
    (a lagging target makes ``x_b/r`` grow and ``sdot`` rise), so the O(dt) Euler error
    does not accumulate; at 0.1 s steps and 2 m/s the target moves 0.2 m per step.

    Integral line-of-sight (``integral_gain`` sigma > 0; Børhaug, Pavlov & Pettersen 2008,
    "Integral LOS control for path following of underactuated marine surface vessels in
    the presence of constant ocean currents", CDC): the cross-track term of eq. (26) uses
    ``y + sigma y_int`` with

        y_int_dot = Xi y / ((y + sigma y_int)^2 + Xi^2),

    integrated by the same explicit Euler step as ``s_r``; a constant current that eq. (26)
    leaves as a steady ``y`` is then taken up by ``y_int`` (the desired heading turns into
    the current and the hull crabs). As in Børhaug et al., the integral replaces eq. (26)'s
    sideslip term ``atan(v/u)`` (``sigma > 0``: ``psi_d = psi_r - atan((y + sigma y_int) /
    sqrt(Xi^2 + x^2))``): with the ground sway v in the heading reference and a heading law
    with integral action, the straight path in a 0.5 m/s cross current at Xi = 10 m goes
    into a saturated ~320 s limit cycle of ±6 m (measured in MuJoCo; stable at Xi = 30 m),
    while the Børhaug form settles to |y| < 1 mm. ``sigma = 0`` is eq. (26) exactly.

    Parameters
    ----------
    path : controllers.paths.ReferencePath
        The reference path.
    lookahead_m : float
        Xi > 0 [m].
    s0 : float
        Initial virtual-target parameter.
    integral_gain : float
        sigma >= 0 [-] (0: no integral).

    Attributes
    ----------
    s_r : float
        Current virtual-target parameter.
    y_int_m : float
        Integral state of the integral LOS [m].
    """

    def __init__(self, path: ReferencePath, lookahead_m: float, s0: float = 0.0,
                 integral_gain: float = 0.0):  # fmt: skip
        if not isinstance(path, ReferencePath):
            raise GuidanceError(
                f"guidance.path: expected a ReferencePath, got {type(path).__name__}"
            )
        self.path = path
        self.lookahead_m = check_lookahead(lookahead_m)
        self.s0 = self._check_s0(s0)
        sigma = float(integral_gain)
        if isinstance(integral_gain, bool) or not (math.isfinite(sigma) and sigma >= 0):
            raise GuidanceError(
                f"guidance.integral_gain = {integral_gain!r}: expected a finite value >= 0"
            )
        self.integral_gain = sigma
        self.reset()

    @staticmethod
    def _check_s0(s0) -> float:
        value = float(s0)
        if not math.isfinite(value):
            raise GuidanceError(f"guidance.s0 = {s0!r}: expected a finite path parameter")
        return value

    def reset(self, s0: float | None = None) -> None:
        """Put the target back at ``s0`` (default: the constructor's) and forget time."""
        if s0 is not None:
            self.s0 = self._check_s0(s0)
        self.s_r = self.s0
        self._t_prev: float | None = None
        self._param_rate = 0.0
        self.y_int_m = 0.0
        self._y_int_rate = 0.0

    @property
    def at_end(self) -> bool:
        """True once ``s_r`` has passed the end of the path's used range (if bounded)."""
        rng = self.path.s_range
        return rng is not None and self.s_r >= rng[1]

    def __call__(self, t_s: float, position_ned_m, u_m_s: float, v_m_s: float):
        """Advance the target to ``t_s`` and return the guidance for this instant.

        Parameters
        ----------
        t_s : float
            Time [s], non-decreasing between calls.
        position_ned_m : array_like
            Vehicle position (x, y, z) NED [m] (z optional, 0 if absent). The vehicle's
            own yaw is not an input: eq. (26) does not depend on it.
        u_m_s, v_m_s : float
            Body surge and sway velocity [m/s].

        Returns
        -------
        GuidanceOutput
        """
        t = float(t_s)
        if self._t_prev is not None:
            dt = t - self._t_prev
            if dt < 0:
                raise GuidanceError(
                    f"guidance.t_s = {t}: time went backwards (previous {self._t_prev})"
                )
            self.s_r += dt * self._param_rate
            self.y_int_m += dt * self._y_int_rate
        self._t_prev = t
        pt = self.path.point(self.s_r)
        x_err, y_err, z_err = path_frame_errors(position_ned_m, pt.position_ned_m, pt.psi_r_rad)
        xi = self.lookahead_m
        root = math.sqrt(xi * xi + x_err * x_err)
        if self.integral_gain > 0:
            y_los = y_err + self.integral_gain * self.y_int_m
            self._y_int_rate = xi * y_err / (y_los * y_los + xi * xi)
        else:
            y_los = y_err
        slip = math.atan2(v_m_s, u_m_s) if self.integral_gain == 0 else 0.0
        psi_d = pt.psi_r_rad - slip - math.atan(y_los / root)
        speed = math.hypot(u_m_s, v_m_s)
        s_dot = speed * (root + x_err) / math.sqrt(root * root + y_err * y_err)
        self._param_rate = s_dot / pt.planar_speed
        return GuidanceOutput(
            psi_d_rad=wrap_angle(psi_d),
            z_d_m=float(pt.position_ned_m[2]),
            x_err_m=float(x_err),
            y_err_m=float(y_err),
            z_err_m=z_err,
            s_r=self.s_r,
            s_dot_m_s=s_dot,
            psi_r_rad=pt.psi_r_rad,
            curvature_1_m=pt.curvature_1_m,
            target_ned_m=pt.position_ned_m,
        )


@dataclass(frozen=True)
class TurnFeedforward:
    """Steady turn of the linear steering model: what holds a yaw rate ``r`` [rad/s].

    The paper's steering law ``delta = u(x)``, ``x = [v, r, psi - psi_d]``, has no integral
    action: on a curved path it holds the turn's rudder only with a standing heading error
    (about 5.7 deg, i.e. ~1 m of path error at Xi = 10 m on the 100 m circle). With this
    feedforward the law regulates the deviation from the steady turn instead::

        x = [v - v_ss, r - r_d, psi - psi_d],   delta = delta_ss + u(x),
        (v_ss, delta_ss) = (v_per_r, rudder_per_r) * r_d,   r_d = p_c(s_r) * sdot_r,

    from the sway and yaw rows of ``xdot = F x + G delta`` at zero acceleration.
    """

    v_per_r: float
    rudder_per_r: float

    @classmethod
    def from_linear_model(cls, f, g) -> TurnFeedforward:
        """From F (rows/cols v, r first) and the rudder column G of the steering model."""
        f = np.asarray(f, dtype=float)
        g = np.asarray(g, dtype=float).reshape(-1)
        m = np.array([[f[0, 0], g[0]], [f[1, 0], g[1]]])
        if abs(np.linalg.det(m)) < 1e-12:
            raise GuidanceError("turn feedforward: the sway/rudder block is singular")
        v_per_r, rudder_per_r = np.linalg.solve(m, -f[:2, 1])
        return cls(float(v_per_r), float(rudder_per_r))

    def trim(self, yaw_rate_rad_s: float) -> tuple[float, float]:
        """``(v_ss [m/s], delta_ss [rad])`` of the steady turn at ``yaw_rate_rad_s``."""
        return self.v_per_r * yaw_rate_rad_s, self.rudder_per_r * yaw_rate_rad_s
