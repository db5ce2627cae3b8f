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

All angles in rad, velocities in m/s and rad/s, forces in N, moments in N m.
"""

from __future__ import annotations

import numpy as np

from auvsim.vehicle import VehicleParams

DOF = ("surge", "sway", "heave", "roll", "pitch", "yaw")


def hydrodynamic_wrench(
    params: VehicleParams, nu_r, rudder_rad: float, stern_rad: float
) -> np.ndarray:
    """Hydrodynamic wrench tau_h on the hull from the relative velocity and fin angles.

    Parameters
    ----------
    params : VehicleParams
    nu_r : array_like, shape (6,)
        Body velocity relative to the water (u, v, w, p, q, r) [m/s, rad/s], FRD.
    rudder_rad, stern_rad : float
        Actual fin angles [rad].

    Returns
    -------
    numpy.ndarray, shape (6,)
        (X, Y, Z, K, M, N) about the centre of gravity, body FRD [N, N m].
    """
    c = params.coefficients
    m = params.mass_kg
    u, v, w, p, q, r = (float(x) for x in nu_r)
    uu = u * u
    x_force = (
        c["C_Xuu"] * u * abs(u)
        + c["C_Xvv"] * v * v
        + c["C_Xww"] * w * w
        + c["C_Xrr"] * r * r
        + c["C_Xqq"] * q * q
        + uu * (c["C_Xdrdr"] * rudder_rad * rudder_rad + c["C_Xdsds"] * stern_rad * stern_rad)
    )
    y_force = (
        c["C_Yv"] * u * v
        + (c["C_Yr"] + m) * u * r
        + c["C_Yvv"] * v * abs(v)
        + c["C_Yrr"] * r * abs(r)
        + c["C_Ydr"] * uu * rudder_rad
    )
    z_force = (
        c["C_Zw"] * u * w
        + (c["C_Zq"] - m) * u * q
        + c["C_Zww"] * w * abs(w)
        + c["C_Zqq"] * q * abs(q)
        + c["C_Zds"] * uu * stern_rad
    )
    k_moment = c["C_Kp"] * u * p + c["C_Kpp"] * p * abs(p)
    m_moment = (
        c["C_Mw"] * u * w
        + c["C_Mq"] * u * q
        + c["C_Mww"] * w * abs(w)
        + c["C_Mqq"] * q * abs(q)
        + c["C_Mds"] * uu * stern_rad
    )
    n_moment = (
        c["C_Nv"] * u * v
        + c["C_Nr"] * u * r
        + c["C_Nvv"] * v * abs(v)
        + c["C_Nrr"] * r * abs(r)
        + c["C_Ndr"] * uu * rudder_rad
    )
    return np.array([x_force, y_force, z_force, k_moment, m_moment, n_moment])


def buoyancy_wrench(params: VehicleParams, rot_nb) -> np.ndarray:
    """Buoyancy force at the centre of buoyancy, body FRD [N, N m].

    Parameters
    ----------
    rot_nb : array_like, shape (3, 3)
        Rotation from body FRD to NED.
    """
    force = np.asarray(rot_nb).T @ np.array([0.0, 0.0, -params.buoyancy_n])
    return np.concatenate([force, np.cross(params.r_cb_m, force)])


def weight_wrench(params: VehicleParams, rot_nb) -> np.ndarray:
    """Weight at the centre of gravity (the body origin), body FRD [N, N m]."""
    force = np.asarray(rot_nb).T @ np.array([0.0, 0.0, params.weight_n])
    return np.concatenate([force, np.zeros(3)])


def rigid_body_coriolis(params: VehicleParams, nu) -> np.ndarray:
    """C_RB(nu) nu for a body with its origin at the centre of gravity [N, N m]."""
    u, v, w, p, q, r = (float(x) for x in nu)
    m = params.mass_kg
    ix, iy, iz = params.inertia_kg_m2
    return np.array(
        [
            m * (q * w - r * v),
            m * (r * u - p * w),
            m * (p * v - q * u),
            (iz - iy) * q * r,
            (ix - iz) * r * p,
            (iy - ix) * p * q,
        ]
    )


def body_acceleration(
    params: VehicleParams,
    nu,
    rot_nb,
    rudder_rad: float,
    stern_rad: float,
    thrust_n: float,
    current_ned_m_s=(0.0, 0.0, 0.0),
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

    Returns
    -------
    numpy.ndarray, shape (6,)
        d/dt of nu in the body frame [m/s², rad/s²].
    """
    nu = np.asarray(nu, dtype=float)
    rot_nb = np.asarray(rot_nb, dtype=float)
    current_body = rot_nb.T @ np.asarray(current_ned_m_s, dtype=float)
    nu_r = nu.copy()
    nu_r[:3] -= current_body
    # d/dt of the body-frame current for a current constant in NED: -omega x nu_c.
    current_dot = np.concatenate([-np.cross(nu[3:], current_body), np.zeros(3)])
    tau = (
        hydrodynamic_wrench(params, nu_r, rudder_rad, stern_rad)
        + np.array([thrust_n, 0, 0, 0, 0, 0])
        + buoyancy_wrench(params, rot_nb)
        + weight_wrench(params, rot_nb)
        - rigid_body_coriolis(params, nu)
        + params.added_mass_diag * current_dot
    )
    return tau / params.total_mass_diag


def rigid_body_solver_wrench(params: VehicleParams, nu, rot_nb, nu_dot) -> np.ndarray:
    """Wrench to apply to a rigid-body solver so that it follows ``nu_dot``.

    A rigid-body solver with gravity (MuJoCo) integrates
    ``M_RB nu_dot + C_RB(nu) nu = tau_applied + g_W``; the applied wrench that makes it
    follow the full hydrodynamic model is therefore known in closed form from the state:
    ``tau_applied = M_RB nu_dot + C_RB(nu) nu - g_W``. No acceleration is lagged.
    """
    return (
        params.rigid_mass_diag * nu_dot
        + rigid_body_coriolis(params, nu)
        - weight_wrench(params, rot_nb)
    )
