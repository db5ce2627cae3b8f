"""6-DOF hydrodynamics of the INFANTE hull as pure functions (no MuJoCo inside).

Equations of motion (Fossen form, body FRD, origin at the centre of gravity)::

    M nu_dot + C_RB(nu) nu = tau_h(nu_r, delta) + tau_T + g_B(eta) + g_W(eta) + M_A nu_c_dot

with ``M = M_RB + M_A`` diagonal, ``nu_r = nu - nu_c`` the velocity relative to a current
constant in NED, ``tau_h`` the hydrodynamic wrench in the coefficient form of the paper
(eqs. 1, 3, 5; added-mass Coriolis and Munk terms lumped into the velocity coefficients),
``g_B``, ``g_W`` buoyancy and weight. In the steering plane with p = q = w = 0 and no
current this is exactly the paper's model, whatever the rigid-body mass: the paper's
``C_Yr`` includes ``-m`` (its f_s1), so the hydrodynamic sway force carries ``+ m u r``
to cancel the rigid-body term that ``C_RB`` (and MuJoCo) supplies; likewise ``C_Zq``
includes ``+m`` in heave.

With an ocean (:mod:`auvsim.physics.ocean`) the water velocity varies in space and time;
its :class:`OceanTerms` carry the water's material acceleration ``a_f = Dc/Dt`` (local and
convective), which enters both the added-mass term, ``M_A nu_c_dot`` with
``nu_c_dot = R^T a_f - omega x nu_c`` (the body-frame rate of the water velocity), and the
Froude-Krylov force ``f (B/g) R^T a_f`` (at the centroid of the submerged part, with the
buoyancy ``f B``: the two are the force of the undisturbed pressure field). They also
scale buoyancy, the added mass ``M_A``
(in the inertia and in that term) and the hydrodynamic wrench by the submerged fraction f
of the hull (the centre of buoyancy moves to the submerged part's centroid): out of the
water (f = 0) the hull falls at g. The rate of change of f (the momentum of the water a
hull picks up as it enters, slamming) is not modelled. Near the surface the hull radiates
waves: heave and pitch damping of :mod:`auvsim.physics.hull_shape`.

All angles in rad, velocities in m/s and rad/s, forces in N, moments in N m.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from auvsim.physics.vehicle import VehicleParams

DOF = ("surge", "sway", "heave", "roll", "pitch", "yaw")
_NO_WRENCH = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


class OceanTerms(NamedTuple):
    """What the ocean adds to the wrench of one hull (body FRD).

    Attributes
    ----------
    accel : 3 floats
        The water's material acceleration in body axes, R^T Dc/Dt [m/s^2] (added to the
        rotation term -omega x nu_c of the body-frame rate of the water velocity).
    fk : 3 floats
        Froude-Krylov force of that acceleration, (B/g) f R^T Dc/Dt [N], at the centroid
        of the submerged part.
    fraction : float
        Submerged fraction f of the hull (scales buoyancy and tau_h).
    cb : 3 floats
        Offset of the submerged part's centroid from the centre of buoyancy (the hull
        shape's centre) [m].
    heave_damping, pitch_damping : float
        Wave radiation damping at this depth [N s/m, N m s/rad]
        (:class:`~auvsim.physics.hull_shape.RadiationDamping`): a force ``-B_33 w_r``
        along the vertical (w_r: the vertical velocity relative to the water) and a pitch
        moment ``-B_55 q``.
    """

    accel: tuple
    fk: tuple
    fraction: float
    cb: tuple
    heave_damping: float = 0.0
    pitch_damping: float = 0.0


def hydrodynamic_wrench(
    params: VehicleParams, nu_r, rudder_rad: float, stern_rad: float
) -> np.ndarray:
    """Hydrodynamic wrench tau_h on the hull from the relative velocity and fin angles.

    The paper's forward-speed forms (eqs. 1, 3, 5), written so that they stay physical at
    low and reverse relative surge u and equal the paper's, bit for bit, for u > 0 at
    incidences below 45 deg:

    - the damping terms C_Yv, C_Zw, C_Kp, C_Mq, C_Nr scale with |u| (they dissipate in
      either direction; the cross terms C_Yr, C_Zq, C_Mw, C_Nv, whose Munk and added-mass
      parts are odd in u, keep u);
    - the fin forces scale with u|u| (the flow over a fin reverses with u);
    - the axial-drag increments of incidence and turning (C_Xvv, C_Xww, C_Xrr, C_Xqq) take
      the share ``phi = u / max(|u|, V_x)`` of the axial flow, V_x the rms cross-flow speed
      over the hull, ``sqrt(v^2 + w^2 + (I_y q^2 + I_z r^2) / m)`` (radii of gyration): 1 up
      to 45 deg of incidence, -1 astern, 0 in pure cross-flow, where a fore-aft symmetric
      hull feels no axial force.

    Parameters
    ----------
    params : VehicleParams
    nu_r : array_like, shape (6,)
        Body velocity relative to the water (u, v, w, p, q, r) [m/s, rad/s], FRD.
    rudder_rad, stern_rad : float
        Actual fin angles [rad].

    Returns
    -------
    tuple of 6 float
        (X, Y, Z, K, M, N) about the centre of gravity, body FRD [N, N m].
    """
    c = params.coefficients
    m = params.mass_kg
    u, v, w, p, q, r = nu_r
    uu = u * abs(u)  # fin lift and drag: odd in u (the flow over the fins reverses)
    au = abs(u)  # damping: dissipative both ways
    phi = _axial_share(params, u, v, w, q, r)
    x_force = (
        c["C_Xuu"] * u * abs(u)
        + c["C_Xvv"] * v * v * phi
        + c["C_Xww"] * w * w * phi
        + c["C_Xrr"] * r * r * phi
        + c["C_Xqq"] * q * q * phi
        + uu * (c["C_Xdrdr"] * rudder_rad * rudder_rad + c["C_Xdsds"] * stern_rad * stern_rad)
    )
    y_force = (
        c["C_Yv"] * au * v
        + (c["C_Yr"] + m) * u * r
        + c["C_Yvv"] * v * abs(v)
        + c["C_Yrr"] * r * abs(r)
        + c["C_Ydr"] * uu * rudder_rad
    )
    z_force = (
        c["C_Zw"] * au * w
        + (c["C_Zq"] - m) * u * q
        + c["C_Zww"] * w * abs(w)
        + c["C_Zqq"] * q * abs(q)
        + c["C_Zds"] * uu * stern_rad
    )
    k_moment = c["C_Kp"] * au * p + c["C_Kpp"] * p * abs(p)
    m_moment = (
        c["C_Mw"] * u * w
        + c["C_Mq"] * au * q
        + c["C_Mww"] * w * abs(w)
        + c["C_Mqq"] * q * abs(q)
        + c["C_Mds"] * uu * stern_rad
    )
    n_moment = (
        c["C_Nv"] * u * v
        + c["C_Nr"] * au * r
        + c["C_Nvv"] * v * abs(v)
        + c["C_Nrr"] * r * abs(r)
        + c["C_Ndr"] * uu * rudder_rad
    )
    return (x_force, y_force, z_force, k_moment, m_moment, n_moment)


def _axial_share(params: VehicleParams, u, v, w, q, r) -> float:
    """phi of :func:`hydrodynamic_wrench`: +-1 while the axial flow |u| exceeds the rms
    cross-flow speed, u / that speed beyond."""
    _, iy, iz = params.inertia_kg_m2
    cross2 = v * v + w * w + (iy * q * q + iz * r * r) / params.mass_kg
    if u * u >= cross2:
        return 1.0 if u >= 0 else -1.0
    return u / math.sqrt(cross2)


def _down_axis_in_body(rot_nb) -> tuple[float, float, float]:
    """The NED down axis expressed in body FRD: the third row of ``rot_nb``."""
    row = rot_nb[2]
    return float(row[0]), float(row[1]), float(row[2])


def buoyancy_wrench(params: VehicleParams, rot_nb) -> np.ndarray:
    """Buoyancy force at the centre of buoyancy, body FRD [N, N m].

    Parameters
    ----------
    rot_nb : array_like, shape (3, 3)
        Rotation from body FRD to NED.
    """
    return np.array(_buoyancy(params, _down_axis_in_body(np.asarray(rot_nb))))


def _buoyancy(params: VehicleParams, down_b, terms: OceanTerms | None = None) -> tuple[float, ...]:
    """Buoyancy at the centre of buoyancy; with ``terms``, rho g V_sub = f B and the
    Froude-Krylov force, both at the submerged part's centroid (they are the one force of
    the undisturbed pressure field, rho V_sub (a_f - g))."""
    b = params.buoyancy_n
    xb, yb, zb = params.r_cb_m
    if terms is None:
        fx, fy, fz = -b * down_b[0], -b * down_b[1], -b * down_b[2]
    else:
        b *= terms.fraction
        xb, yb, zb = xb + terms.cb[0], yb + terms.cb[1], zb + terms.cb[2]
        fk = terms.fk
        fx, fy, fz = fk[0] - b * down_b[0], fk[1] - b * down_b[1], fk[2] - b * down_b[2]
    return (fx, fy, fz, yb * fz - zb * fy, zb * fx - xb * fz, xb * fy - yb * fx)


def weight_wrench(params: VehicleParams, rot_nb) -> np.ndarray:
    """Weight at the centre of gravity (the body origin), body FRD [N, N m]."""
    w = params.weight_n
    down_b = _down_axis_in_body(np.asarray(rot_nb))
    return np.array([w * down_b[0], w * down_b[1], w * down_b[2], 0.0, 0.0, 0.0])


def rigid_body_coriolis(params: VehicleParams, nu) -> np.ndarray:
    """C_RB(nu) nu for a body with its origin at the centre of gravity [N, N m]."""
    return np.array(_rigid_body_coriolis(params, *(float(x) for x in nu)))


def _rigid_body_coriolis(params: VehicleParams, u, v, w, p, q, r) -> tuple[float, ...]:
    m = params.mass_kg
    ix, iy, iz = params.inertia_kg_m2
    return (
        m * (q * w - r * v),
        m * (r * u - p * w),
        m * (p * v - q * u),
        (iz - iy) * q * r,
        (ix - iz) * r * p,
        (iy - ix) * p * q,
    )


def body_acceleration(
    params: VehicleParams,
    nu,
    rot_nb,
    rudder_rad: float,
    stern_rad: float,
    thrust_n: float,
    current_ned_m_s=(0.0, 0.0, 0.0),
    external_wrench=_NO_WRENCH,
) -> np.ndarray:
    """Exact body acceleration nu_dot from the state, added mass included in closed form.

    Parameters
    ----------
    nu : array_like, shape (6,)
        Body velocity w.r.t. NED (u, v, w, p, q, r), FRD [m/s, rad/s].
    rot_nb : array_like, shape (3, 3)
        Rotation from body FRD to NED.
    rudder_rad, stern_rad : float
        Actual fin angles [rad].
    thrust_n : float
        Propeller thrust along body +x [N].
    current_ned_m_s : array_like, shape (3,)
        Water velocity, constant in NED [m/s].
    external_wrench : array_like, shape (6,)
        Any further wrench on the hull, body FRD [N, N m] (e.g. the paper's process
        disturbance w1 through C_s1, C_s2).

    Returns
    -------
    numpy.ndarray, shape (6,)
        d/dt of nu in the body frame [m/s², rad/s²].
    """
    rot_nb = np.asarray(rot_nb, dtype=float)
    current_b = rot_nb.T @ np.asarray(current_ned_m_s, dtype=float)
    return np.array(
        _body_acceleration(
            params,
            [float(x) for x in nu],
            _down_axis_in_body(rot_nb),
            float(rudder_rad),
            float(stern_rad),
            float(thrust_n),
            current_b.tolist(),
            [float(x) for x in external_wrench],
        )
    )


def _body_acceleration(
    params, nu, down_b, rudder, stern, thrust, current_b, external=_NO_WRENCH, terms=None
) -> tuple:
    """Scalar core of :func:`body_acceleration` (lists of floats in, tuple out);
    ``terms`` (:class:`OceanTerms`) for a varying ocean, None for a constant current."""
    u, v, w, p, q, r = nu
    cu, cv, cw = current_b
    nu_r = (u - cu, v - cv, w - cw, p, q, r)
    # d/dt of the body-frame current for a current constant in NED: -omega x nu_c.
    cdot = (-(q * cw - r * cv), -(r * cu - p * cw), -(p * cv - q * cu))
    hydro = hydrodynamic_wrench(params, nu_r, rudder, stern)
    if terms is not None:
        cdot = tuple(c + x for c, x in zip(cdot, terms.accel))
        hydro = tuple(h * terms.fraction for h in hydro)
        if terms.heave_damping or terms.pitch_damping:
            d0, d1, d2 = down_b
            heave = -terms.heave_damping * (d0 * nu_r[0] + d1 * nu_r[1] + d2 * nu_r[2])
            h = hydro
            hydro = (h[0] + heave * d0, h[1] + heave * d1, h[2] + heave * d2, h[3],
                     h[4] - terms.pitch_damping * q, h[5])  # fmt: skip
    buoy = _buoyancy(params, down_b, terms)
    coriolis = _rigid_body_coriolis(params, u, v, w, p, q, r)
    weight = params.weight_n
    added = params.added_mass_tuple
    total = params.total_mass_tuple
    if terms is not None and terms.fraction != 1.0:  # the water entrained by the wet part
        added = tuple(a * terms.fraction for a in added)
        total = tuple(m + a for m, a in zip(params.rigid_mass_tuple, added))
    e = external
    tau = (
        hydro[0] + thrust + buoy[0] + weight * down_b[0] - coriolis[0] + added[0] * cdot[0] + e[0],
        hydro[1] + buoy[1] + weight * down_b[1] - coriolis[1] + added[1] * cdot[1] + e[1],
        hydro[2] + buoy[2] + weight * down_b[2] - coriolis[2] + added[2] * cdot[2] + e[2],
        hydro[3] + buoy[3] - coriolis[3] + e[3],
        hydro[4] + buoy[4] - coriolis[4] + e[4],
        hydro[5] + buoy[5] - coriolis[5] + e[5],
    )
    return tuple(t / mt for t, mt in zip(tau, total))


def rigid_body_solver_wrench(params: VehicleParams, nu, rot_nb, nu_dot) -> np.ndarray:
    """Wrench to apply to a rigid-body solver so that it follows ``nu_dot``.

    A rigid-body solver with gravity (MuJoCo) integrates
    ``M_RB nu_dot + C_RB(nu) nu = tau_applied + g_W``; the applied wrench that makes it
    follow the full hydrodynamic model is therefore known in closed form from the state:
    ``tau_applied = M_RB nu_dot + C_RB(nu) nu - g_W``. No acceleration is lagged.
    """
    return np.array(
        _rigid_body_solver_wrench(
            params,
            [float(x) for x in nu],
            _down_axis_in_body(np.asarray(rot_nb)),
            [float(x) for x in nu_dot],
        )
    )


def _rigid_body_solver_wrench(params, nu, down_b, nu_dot) -> tuple:
    coriolis = _rigid_body_coriolis(params, *nu)
    rigid = params.rigid_mass_tuple
    weight = params.weight_n
    return tuple(
        rigid[i] * nu_dot[i] + coriolis[i] - (weight * down_b[i] if i < 3 else 0.0)
        for i in range(6)
    )


def solver_wrench_from_state(
    params, nu, down_b, rudder, stern, thrust, current_b, external=_NO_WRENCH, terms=None
) -> tuple:
    """Scalar hot path of the MuJoCo callback: state -> applied body wrench (tuple of 6)."""
    nu_dot = _body_acceleration(
        params, nu, down_b, rudder, stern, thrust, current_b, external, terms
    )
    return _rigid_body_solver_wrench(params, nu, down_b, nu_dot)
