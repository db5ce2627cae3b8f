"""Sympy models of the vehicle's steering and diving planes for the NHSF synthesis.

Built from a coefficient container ``params`` (anything with ``params[name]`` returning a
float, e.g. :class:`auvsim.physics.vehicle.VehicleParams`; nothing is retyped here). The
equations are those :mod:`auvsim.physics.hydrodynamics` integrates, restricted to one plane at
constant surge speed u (paper eqs. 3, 5, 7):

Steering, x = [v, r, psi - psi_d], input rudder delta_r, disturbance w1::

    (m - Y_vdot) v_dot = C_Yv u v + C_Yr u r + C_Yvv v|v| + C_Yrr r|r| + C_Ydr u^2 dr + C_s1 w1
    (I_z - N_rdot) r_dot = C_Nv u v + C_Nr u r + C_Nvv v|v| + C_Nrr r|r| + C_Ndr u^2 dr + C_s2 w1
    psi_dot = r

(``C_Yr`` already includes the rigid-body ``-m``, as the paper's f_s1.) Diving,
x = [w, q, theta, z - z_d], input stern plane delta_s, disturbance w1 (heave force C_s1 w1,
pitch moment C_s2 w1)::

    (m - Z_wdot) w_dot = C_Zw u w + C_Zq u q + C_Zww w|w| + C_Zqq q|q| + C_Zds u^2 ds
                         + (W - B) cos(theta)
    (I_y - M_qdot) q_dot = C_Mw u w + C_Mq u q + C_Mww w|w| + C_Mqq q|q| + C_Mds u^2 ds
                           + B (z_b sin(theta) + x_b cos(theta))
    theta_dot = q,     z_dot = -u sin(theta) + w cos(theta)

(``C_Zq`` includes the rigid-body ``+m``; roll is zero; ``(x_b, z_b)`` is the centre of
buoyancy relative to the centre of gravity, FRD.)

The terms ``a|a|`` are not analytic at a = 0. The paper expands at v0 = 0.01 > 0, where
``v|v| = v^2``; that is the default here (``abs_terms="square"``), documented as the paper's
choice (its f_s^[2] has v^2 and r^2 terms). ``abs_terms="drop"`` is the symmetric
alternative: the odd function a|a| has no polynomial Taylor term of degree >= 2 common to
both sides of 0, so it is left out of the design model (the physics keeps it).
``abs_terms="odd"`` expands a smooth odd surrogate instead (issue 19 item 3)::

    a|a|  ~  s_eps(a) = a (sqrt(a^2 + eps^2) - eps) = a^3/(2 eps) - a^5/(8 eps^3) + ...

odd like the drag, so no even Taylor term appears (the order-2 law has no v^2 term acting
one way only), with zero slope at 0, so the linear model, Theta and u[1] stay the paper's;
``|s_eps(a) - a|a|| <= eps |a|`` everywhere. Its series converges only for ``|a| < eps``,
so :data:`ODD_EPSILON` = 1 (m/s for v, rad/s for r) puts the whole operating range inside
it; the price is a softer drag for small |a| (``s_1(0.5) = 0.24 * 0.5|0.5|``). Measured
(MuJoCo, +-600 N constant sway force, gamma = 1.2 gamma_min): the order-3 law with
eps = 1 keeps its equilibrium for both signs, with eps = 0.1, 0.3 or 0.5 it loses it for
both (its cubic terms ~ 1/eps act far outside the radius of convergence).

Augmentations (issue 19), applied to a :class:`PlaneModel` and giving another one:

- :func:`with_integral`: integral action, the state ``xi = integral of the error state``
  (steering ``psi - psi_d``, diving ``z - z_d``) appended, ``xi_dot = e``, penalised with
  weight ``W_i`` in h1 (a constant current's steady error then needs ``xi`` to hold the
  fin, and the law's equilibrium has ``e = 0``);
- :func:`with_servo`: the fin servo ``delta_dot = (u - delta) / tau`` as a state, the law's
  output now the servo command u; the actual fin angle delta enters the hull through the
  plane's old input column and is penalised with the plane's ``W_su`` (what the paper's
  ``L_s12 delta`` penalises), the command with ``W_cmd`` (chi = W_cmd^2).
"""

from __future__ import annotations

from dataclasses import dataclass

from controllers.hinf_synthesis import SynthesisError

__all__ = [
    "PlaneModel",
    "steering_model",
    "diving_model",
    "with_integral",
    "with_servo",
    "ABS_TERMS",
    "ODD_EPSILON",
]

ABS_TERMS = ("square", "drop", "odd")
#: eps of the odd surrogate ``a (sqrt(a^2 + eps^2) - eps)`` of a|a| (unit of a).
ODD_EPSILON = 1.0
#: Default penalty weight W_i on the integral state (h1 = W_i xi).
INTEGRAL_WEIGHT = 0.1

#: Coefficients each plane reads (the cache key hashes their values).
STEERING_COEFFICIENTS = (
    "m_minus_Y_vdot_kg", "Iz_minus_N_rdot_kg_m2",
    "C_Yv", "C_Yr", "C_Yvv", "C_Yrr", "C_Ydr",
    "C_Nv", "C_Nr", "C_Nvv", "C_Nrr", "C_Ndr",
)  # fmt: skip
DIVING_COEFFICIENTS = (
    "m_minus_Z_wdot_kg", "Iy_minus_M_qdot_kg_m2",
    "C_Zw", "C_Zq", "C_Zww", "C_Zqq", "C_Zds",
    "C_Mw", "C_Mq", "C_Mww", "C_Mqq", "C_Mds",
)  # fmt: skip


@dataclass(frozen=True)
class PlaneModel:
    """A plane's plant in sympy, ready for :func:`controllers.hinf_synthesis.taylor_model`.

    Attributes
    ----------
    plane : str
        ``"steering"`` or ``"diving"``.
    symbols : tuple of sympy.Symbol
        The state (deviation from the operating point, the origin).
    f : sympy.Matrix (n x 1)
    g1 : sympy.Matrix (n x 1)
        The w1 column (C_s1, C_s2).
    g2 : sympy.Matrix (n x 1)
        The fin column.
    state_weights : tuple of float
        W_s1..W_sn (penalty h1 = diag(W_s) x, eq. 8).
    wsu : float
        Control weight W_su (chi = W_su^2).
    state_names : tuple of str
    angle_index : int or None
        Index of the state that is an angle error to wrap at run time (yaw error).
    key : dict
        Every number the model was built from (for cache keys).
    integral_index : int or None
        Index of the integral state (:func:`with_integral`), ``None`` without one.
    integrated_index : int or None
        Index of the error state it integrates.
    servo_index : int or None
        Index of the fin-angle state (:func:`with_servo`), ``None`` without one.
    servo_tau_s : float or None
        Servo time constant of the model [s].
    """

    plane: str
    symbols: tuple
    f: object
    g1: object
    g2: object
    state_weights: tuple
    wsu: float
    state_names: tuple
    angle_index: int | None
    key: dict
    integral_index: int | None = None
    integrated_index: int | None = None
    servo_index: int | None = None
    servo_tau_s: float | None = None

    @property
    def plant_states(self) -> int:
        """Number of the plane's own states (before any augmentation)."""
        return (
            len(self.symbols) - (self.integral_index is not None) - (self.servo_index is not None)
        )


def _abs_square(a, abs_terms: str, eps: float = ODD_EPSILON):
    import sympy as sp

    if abs_terms == "square":
        return a**2
    if abs_terms == "odd":
        e = sp.Float(eps)
        return a * (sp.sqrt(a**2 + e**2) - e)
    return 0


def _check_epsilon(eps) -> float:
    import math

    if (
        isinstance(eps, bool)
        or not isinstance(eps, (int, float))
        or not (math.isfinite(eps) and eps > 0)
    ):
        raise SynthesisError(f"abs_epsilon = {eps!r}: expected a finite value > 0")
    return float(eps)


def _check(speed_m_s, abs_terms, state_weights, n, wsu):
    import math

    if not (math.isfinite(speed_m_s) and speed_m_s > 0):
        raise SynthesisError(f"speed_m_s = {speed_m_s!r}: expected a finite surge speed > 0 m/s")
    if abs_terms not in ABS_TERMS:
        raise SynthesisError(f"abs_terms = {abs_terms!r}: expected one of {ABS_TERMS}")
    if len(state_weights) != n:
        raise SynthesisError(f"state_weights = {state_weights!r}: expected {n} values")
    return float(speed_m_s), tuple(float(x) for x in state_weights), float(wsu)


def steering_model(
    params,
    speed_m_s: float = 2.0,
    wsu: float = 1.0,
    state_weights=(1.0, 1.0, 1.0),
    c_s1: float = 1.0,
    c_s2: float = 1.0,
    *,
    abs_terms: str = "square",
    abs_epsilon: float = ODD_EPSILON,
) -> PlaneModel:
    """Steering-plane plant x = [v, r, psi - psi_d] (m/s, rad/s, rad), input rudder [rad].

    Parameters
    ----------
    params : mapping-like
        ``params[name]`` for the names in :data:`STEERING_COEFFICIENTS`.
    speed_m_s : float
        Constant surge speed u0 [m/s].
    wsu : float
        W_su; state_weights : W_s1..W_s3 (paper Table 2: all 1).
    c_s1, c_s2 : float
        Disturbance input coefficients (sway force [N], yaw moment [N m] per unit w1).
    abs_terms : {"square", "drop", "odd"}
        Treatment of v|v|, r|r| (see the module docstring).
    abs_epsilon : float
        eps of the odd surrogate (``abs_terms="odd"`` only), > 0, unit of the variable.
    """
    import sympy as sp

    speed, weights, wsu = _check(speed_m_s, abs_terms, state_weights, 3, wsu)
    eps = _check_epsilon(abs_epsilon)
    c = {name: float(params[name]) for name in STEERING_COEFFICIENTS}
    v, r, e = sp.symbols("v r psi_e")
    u = sp.Float(speed)
    m_y, i_z = sp.Float(c["m_minus_Y_vdot_kg"]), sp.Float(c["Iz_minus_N_rdot_kg_m2"])
    vv, rr = _abs_square(v, abs_terms, eps), _abs_square(r, abs_terms, eps)
    f = sp.Matrix(
        [
            (c["C_Yv"] * u * v + c["C_Yr"] * u * r + c["C_Yvv"] * vv + c["C_Yrr"] * rr) / m_y,
            (c["C_Nv"] * u * v + c["C_Nr"] * u * r + c["C_Nvv"] * vv + c["C_Nrr"] * rr) / i_z,
            r,
        ]
    )
    g1 = sp.Matrix([c_s1 / m_y, c_s2 / i_z, 0])
    g2 = sp.Matrix([c["C_Ydr"] * u**2 / m_y, c["C_Ndr"] * u**2 / i_z, 0])
    key = {
        "plane": "steering",
        "coefficients": c,
        "speed_m_s": speed,
        "c_s": [float(c_s1), float(c_s2)],
        "abs_terms": abs_terms,
        **({"abs_epsilon": eps} if abs_terms == "odd" else {}),
    }
    return PlaneModel(
        plane="steering",
        symbols=(v, r, e),
        f=f,
        g1=g1,
        g2=g2,
        state_weights=weights,
        wsu=wsu,
        state_names=("v", "r", "psi_e"),
        angle_index=2,
        key=key,
    )


def diving_model(
    params,
    speed_m_s: float = 2.0,
    wsu: float = 1.0,
    state_weights=(1.0, 1.0, 1.0, 1.0),
    c_s1: float = 1.0,
    c_s2: float = 1.0,
    *,
    abs_terms: str = "square",
    abs_epsilon: float = ODD_EPSILON,
) -> PlaneModel:
    """Diving-plane plant x = [w, q, theta, z - z_d] (m/s, rad/s, rad, m), input stern [rad].

    ``params`` also needs ``weight_n``, ``buoyancy_n`` and ``r_cb_m`` attributes (as
    :class:`auvsim.physics.vehicle.VehicleParams`) for the restoring terms; a vehicle that is not
    trimmed (W != B or x_b != 0) has no equilibrium at the origin and is refused by the
    synthesis.
    """
    import sympy as sp

    speed, weights, wsu = _check(speed_m_s, abs_terms, state_weights, 4, wsu)
    eps = _check_epsilon(abs_epsilon)
    c = {name: float(params[name]) for name in DIVING_COEFFICIENTS}
    weight, buoyancy = float(params.weight_n), float(params.buoyancy_n)
    x_b, _y_b, z_b = (float(a) for a in params.r_cb_m)
    w, q, th, dz = sp.symbols("w q theta z_e")
    u = sp.Float(speed)
    m_z, i_y = sp.Float(c["m_minus_Z_wdot_kg"]), sp.Float(c["Iy_minus_M_qdot_kg_m2"])
    ww, qq = _abs_square(w, abs_terms, eps), _abs_square(q, abs_terms, eps)
    heave = (
        c["C_Zw"] * u * w
        + c["C_Zq"] * u * q
        + c["C_Zww"] * ww
        + c["C_Zqq"] * qq
        + (weight - buoyancy) * sp.cos(th)
    )
    pitch = (
        c["C_Mw"] * u * w
        + c["C_Mq"] * u * q
        + c["C_Mww"] * ww
        + c["C_Mqq"] * qq
        + buoyancy * (z_b * sp.sin(th) + x_b * sp.cos(th))
    )
    f = sp.Matrix([heave / m_z, pitch / i_y, q, -u * sp.sin(th) + w * sp.cos(th)])
    g1 = sp.Matrix([c_s1 / m_z, c_s2 / i_y, 0, 0])
    g2 = sp.Matrix([c["C_Zds"] * u**2 / m_z, c["C_Mds"] * u**2 / i_y, 0, 0])
    key = {
        "plane": "diving",
        "coefficients": c,
        "restoring": [weight, buoyancy, x_b, z_b],
        "speed_m_s": speed,
        "c_s": [float(c_s1), float(c_s2)],
        "abs_terms": abs_terms,
        **({"abs_epsilon": eps} if abs_terms == "odd" else {}),
    }
    return PlaneModel(
        plane="diving",
        symbols=(w, q, th, dz),
        f=f,
        g1=g1,
        g2=g2,
        state_weights=weights,
        wsu=wsu,
        state_names=("w", "q", "theta", "z_e"),
        angle_index=None,
        key=key,
    )


def _positive(name: str, value) -> float:
    import math

    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not (math.isfinite(value) and value > 0)
    ):
        raise SynthesisError(f"{name} = {value!r}: expected a finite value > 0")
    return float(value)


def with_integral(plane: PlaneModel, weight: float = INTEGRAL_WEIGHT) -> PlaneModel:
    """``plane`` with integral action: ``xi = integral of the error state`` appended.

    The error state is steering ``psi - psi_d`` [rad] (xi in rad s) or diving ``z - z_d``
    [m] (xi in m s). ``xi_dot = e``; xi is penalised as ``W_i xi`` (h1 gets one more row);
    w1 and the fin do not act on it. Apply before :func:`with_servo`.

    Parameters
    ----------
    plane : PlaneModel
        A steering or diving model without augmentation.
    weight : float
        W_i > 0 [1/s of the error's unit].

    Raises
    ------
    SynthesisError
        ``plane`` already augmented, or ``weight`` not a finite value > 0.
    """
    import sympy as sp

    if plane.integral_index is not None or plane.servo_index is not None:
        raise SynthesisError("with_integral: the plane is already augmented (apply it first, once)")
    weight = _positive("integral weight W_i", weight)
    error = {"steering": 2, "diving": 3}[plane.plane]
    name = {"steering": "psi_i", "diving": "z_i"}[plane.plane]
    xi = sp.Symbol(name)
    n = len(plane.symbols)
    return PlaneModel(
        plane=plane.plane,
        symbols=(*plane.symbols, xi),
        f=plane.f.col_join(sp.Matrix([plane.symbols[error]])),
        g1=plane.g1.col_join(sp.zeros(1, plane.g1.shape[1])),
        g2=plane.g2.col_join(sp.zeros(1, plane.g2.shape[1])),
        state_weights=(*plane.state_weights, weight),
        wsu=plane.wsu,
        state_names=(*plane.state_names, name),
        angle_index=plane.angle_index,
        key={**plane.key, "integral_weight": weight},
        integral_index=n,
        integrated_index=error,
    )


def with_servo(plane: PlaneModel, tau_s: float, command_weight: float | None = None) -> PlaneModel:
    """``plane`` with its fin servo ``delta_dot = (u - delta) / tau`` as the last state.

    The fin angle delta [rad] drives the hull through the plane's input column; the new
    input u is the servo command [rad]. Penalty: delta with the plane's ``W_su`` (a state
    weight now), u with ``command_weight`` (chi = W_cmd^2).

    Parameters
    ----------
    plane : PlaneModel
        A plane model, with or without :func:`with_integral`.
    tau_s : float
        Servo time constant tau > 0 [s] (model/infante.xml: 0.2 s).
    command_weight : float, optional
        W_cmd > 0; default the plane's W_su (the fin and its command weighted alike; a
        cheaper command, e.g. 0.1, gives ~10x the gains and a servo pole near -50 1/s,
        which the ±45° fin limit and the 0.1 s control period do not follow).

    Raises
    ------
    SynthesisError
        ``plane`` already has a servo state, or a value not finite and > 0.
    """
    import sympy as sp

    if plane.servo_index is not None:
        raise SynthesisError("with_servo: the plane already has a servo state")
    tau = _positive("servo time constant tau_s", tau_s)
    command_weight = _positive(
        "servo command weight W_cmd", plane.wsu if command_weight is None else command_weight
    )
    delta = sp.Symbol("delta")
    n = len(plane.symbols)
    tau_f = sp.Float(tau)
    return PlaneModel(
        plane=plane.plane,
        symbols=(*plane.symbols, delta),
        f=(plane.f + plane.g2 * delta).col_join(sp.Matrix([-delta / tau_f])),
        g1=plane.g1.col_join(sp.zeros(1, plane.g1.shape[1])),
        g2=sp.zeros(n, 1).col_join(sp.Matrix([1 / tau_f])),
        state_weights=(*plane.state_weights, plane.wsu),
        wsu=command_weight,
        state_names=(*plane.state_names, "delta"),
        angle_index=plane.angle_index,
        key={**plane.key, "servo_tau_s": tau, "servo_command_weight": command_weight},
        integral_index=plane.integral_index,
        integrated_index=plane.integrated_index,
        servo_index=n,
        servo_tau_s=tau,
    )
