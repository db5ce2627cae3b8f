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
"""

from __future__ import annotations

from dataclasses import dataclass

from controllers.hinf_synthesis import SynthesisError

__all__ = ["PlaneModel", "steering_model", "diving_model", "ABS_TERMS"]

ABS_TERMS = ("square", "drop")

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


def _abs_square(a, abs_terms: str):
    if abs_terms == "square":
        return a**2
    return 0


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
    abs_terms : {"square", "drop"}
        Treatment of v|v|, r|r| (see the module docstring).
    """
    import sympy as sp

    speed, weights, wsu = _check(speed_m_s, abs_terms, state_weights, 3, wsu)
    c = {name: float(params[name]) for name in STEERING_COEFFICIENTS}
    v, r, e = sp.symbols("v r psi_e")
    u = sp.Float(speed)
    m_y, i_z = sp.Float(c["m_minus_Y_vdot_kg"]), sp.Float(c["Iz_minus_N_rdot_kg_m2"])
    vv, rr = _abs_square(v, abs_terms), _abs_square(r, abs_terms)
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
) -> PlaneModel:
    """Diving-plane plant x = [w, q, theta, z - z_d] (m/s, rad/s, rad, m), input stern [rad].

    ``params`` also needs ``weight_n``, ``buoyancy_n`` and ``r_cb_m`` attributes (as
    :class:`auvsim.physics.vehicle.VehicleParams`) for the restoring terms; a vehicle that is not
    trimmed (W != B or x_b != 0) has no equilibrium at the origin and is refused by the
    synthesis.
    """
    import sympy as sp

    speed, weights, wsu = _check(speed_m_s, abs_terms, state_weights, 4, wsu)
    c = {name: float(params[name]) for name in DIVING_COEFFICIENTS}
    weight, buoyancy = float(params.weight_n), float(params.buoyancy_n)
    x_b, _y_b, z_b = (float(a) for a in params.r_cb_m)
    w, q, th, dz = sp.symbols("w q theta z_e")
    u = sp.Float(speed)
    m_z, i_y = sp.Float(c["m_minus_Z_wdot_kg"]), sp.Float(c["Iy_minus_M_qdot_kg_m2"])
    ww, qq = _abs_square(w, abs_terms), _abs_square(q, abs_terms)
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
