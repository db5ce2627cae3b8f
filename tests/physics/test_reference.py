"""MuJoCo + callback against an independent Fossen-form integration (scipy, rtol 1e-10).

The reference below re-writes the 6-DOF model in Fossen's matrix form (J(eta), C_RB(nu)
with skew matrices, g(eta) of Fossen eq. 4.6, servo lags) without calling
``auvsim.physics.hydrodynamics``. Two deliberately broken adapters (lagged added mass, forces
applied in the wrong frame) show that the comparison would catch those bugs.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from auvsim.errors import SimulationDiverged
from auvsim.physics import frames, hydrodynamics
from auvsim.physics.simulator import Simulator
from auvsim.physics.vehicle import load_vehicle
from controllers.angles import wrap_angle
from tests.oracles import fossen_rotation

DURATION_S = 200.0
CONTROL_S = 0.1
CURRENT_NED = np.array([0.2, -0.15, 0.05])
POSITION_TOL_M = 1e-3
ATTITUDE_TOL_RAD = 1e-4


def command_schedule(t_s: float) -> tuple[float, float, float]:
    """Rudder [rad], stern plane [rad], thrust [N] commands: steps of all three."""
    rudder = 0.0
    stern = 0.0
    if 10 <= t_s < 70:
        rudder = math.radians(10)
    elif 70 <= t_s < 150:
        rudder = math.radians(-15)
    if 50 <= t_s < 120:
        stern = math.radians(5)
    elif 120 <= t_s < 150:
        stern = math.radians(-5)
    thrust = 600.0 if t_s >= 100 else 400.0
    return rudder, stern, thrust


SWITCH_TIMES_S = (10.0, 50.0, 70.0, 100.0, 120.0, 150.0)


def skew(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def fossen_rhs(params, servo_tau_s, command):
    """d/dt of y = [eta (x, y, z, phi, theta, psi), nu (6), rudder, stern, thrust]."""
    c = params.coefficients
    m = params.mass_kg
    inertia = np.diag(params.inertia_kg_m2)
    m_total = np.diag([c[n] for n in (
        "m_minus_X_udot_kg", "m_minus_Y_vdot_kg", "m_minus_Z_wdot_kg",
        "Ix_minus_K_pdot_kg_m2", "Iy_minus_M_qdot_kg_m2", "Iz_minus_N_rdot_kg_m2",
    )])  # fmt: skip
    m_rb = np.block([[m * np.eye(3), np.zeros((3, 3))], [np.zeros((3, 3)), inertia]])
    m_a = m_total - m_rb
    weight = m * params.gravity_m_s2
    buoy = c["buoyancy_to_weight"] * weight
    xb, yb, zb = params.r_cb_m
    tau_fin, tau_thrust = servo_tau_s

    def rhs(_t, y):
        phi, theta, psi = y[3:6]
        nu = y[6:12]
        rudder, stern, thrust = y[12:15]
        rot = fossen_rotation(phi, theta, psi)
        t_euler = np.array(
            [
                [1, math.sin(phi) * math.tan(theta), math.cos(phi) * math.tan(theta)],
                [0, math.cos(phi), -math.sin(phi)],
                [0, math.sin(phi) / math.cos(theta), math.cos(phi) / math.cos(theta)],
            ]
        )
        nu_c = np.concatenate([rot.T @ CURRENT_NED, np.zeros(3)])
        nu_c_dot = np.concatenate([-np.cross(nu[3:], nu_c[:3]), np.zeros(3)])
        u, v, w, p, q, r = nu - nu_c
        # Fossen C_RB for the origin at the CG: [[0, -m S(nu1)], [-m S(nu1), -S(I nu2)]].
        c_rb = np.block(
            [
                [np.zeros((3, 3)), -m * skew(nu[:3])],
                [-m * skew(nu[:3]), -skew(inertia @ nu[3:])],
            ]
        )
        # Hydrodynamic wrench in the paper's coefficient form (eqs. 1, 3, 5 and assumed planes).
        tau_h = np.array(
            [
                c["C_Xuu"] * u * abs(u) + c["C_Xvv"] * v**2 + c["C_Xww"] * w**2
                + c["C_Xrr"] * r**2 + c["C_Xqq"] * q**2
                + u**2 * (c["C_Xdrdr"] * rudder**2 + c["C_Xdsds"] * stern**2) + thrust,
                c["C_Yv"] * u * v + (c["C_Yr"] + m) * u * r + c["C_Yvv"] * v * abs(v)
                + c["C_Yrr"] * r * abs(r) + c["C_Ydr"] * u**2 * rudder,
                c["C_Zw"] * u * w + (c["C_Zq"] - m) * u * q + c["C_Zww"] * w * abs(w)
                + c["C_Zqq"] * q * abs(q) + c["C_Zds"] * u**2 * stern,
                c["C_Kp"] * u * p + c["C_Kpp"] * p * abs(p),
                c["C_Mw"] * u * w + c["C_Mq"] * u * q + c["C_Mww"] * w * abs(w)
                + c["C_Mqq"] * q * abs(q) + c["C_Mds"] * u**2 * stern,
                c["C_Nv"] * u * v + c["C_Nr"] * u * r + c["C_Nvv"] * v * abs(v)
                + c["C_Nrr"] * r * abs(r) + c["C_Ndr"] * u**2 * rudder,
            ]
        )  # fmt: skip
        st, ct, sf, cf = math.sin(theta), math.cos(theta), math.sin(phi), math.cos(phi)
        # Fossen eq. 4.6 with r_g = 0 (M nu_dot + ... + g(eta) = tau).
        g_eta = np.array(
            [
                (weight - buoy) * st,
                -(weight - buoy) * ct * sf,
                -(weight - buoy) * ct * cf,
                (yb * buoy) * ct * cf - (zb * buoy) * ct * sf,
                -(zb * buoy) * st - (xb * buoy) * ct * cf,
                (xb * buoy) * ct * sf + (yb * buoy) * st,
            ]
        )
        # M_RB nu_dot + M_A (nu_dot - nu_c_dot) + C_RB nu + g = tau_h
        nu_dot = np.linalg.solve(m_total, tau_h - c_rb @ nu - g_eta + m_a @ nu_c_dot)
        eta_dot = np.concatenate([rot @ nu[:3], t_euler @ nu[3:]])
        servo_dot = (np.asarray(command) - y[12:15]) / np.array([tau_fin, tau_fin, tau_thrust])
        return np.concatenate([eta_dot, nu_dot, servo_dot])

    return rhs


def reference_trajectory(vehicle, sample_times_s):
    """Integrate the Fossen reference piecewise between command switches."""
    model = vehicle.model
    servo_tau = (float(model.actuator_dynprm[0, 0]), float(model.actuator_dynprm[2, 0]))
    y = np.zeros(15)
    y[6] = 2.0
    y[14] = 400.0
    edges = [0.0, *SWITCH_TIMES_S, DURATION_S]
    samples = []
    for start, end in zip(edges[:-1], edges[1:]):
        rhs = fossen_rhs(vehicle.params, servo_tau, command_schedule(start))
        inside = [t for t in sample_times_s if start <= t < end or (end == DURATION_S == t)]
        solution = solve_ivp(
            rhs, (start, end), y, method="DOP853", rtol=1e-10, atol=1e-10, dense_output=True
        )
        assert solution.success, solution.message
        samples += [solution.sol(t) for t in inside]
        y = solution.y[:, -1]
    return np.array(samples)


def mujoco_trajectory(sim: Simulator, sample_times_s, duration_s=DURATION_S):
    sim.reset(nu=(2, 0, 0, 0, 0, 0), thrust_n=400.0)
    steps = round(duration_s / CONTROL_S)
    sample_steps = {round(t / CONTROL_S) for t in sample_times_s}
    samples = []
    for k in range(steps + 1):
        if k in sample_steps:
            state = sim.state()
            samples.append(np.concatenate([state.position_ned_m, state.euler_rad]))
        if k < steps:
            sim.set_command(*command_schedule(k * CONTROL_S))
            sim.step()
    return np.array(samples)


@pytest.fixture(scope="module")
def reference(vehicle):
    times = np.arange(0.0, DURATION_S + 1e-9, 1.0)
    return times, reference_trajectory(vehicle, times)


def errors(mujoco_samples, reference_samples):
    position = np.abs(mujoco_samples[:, :3] - reference_samples[: len(mujoco_samples), :3])
    attitude = np.abs(
        wrap_angle(mujoco_samples[:, 3:6] - reference_samples[: len(mujoco_samples), 3:6])
    )
    return position.max(), attitude.max()


@pytest.mark.parametrize("backend", ["native", "python"])
def test_mujoco_matches_independent_fossen_integration(vehicle, reference, backend):
    times, ref = reference
    sim = Simulator(
        vehicle, control_period_s=CONTROL_S, current_ned_m_s=CURRENT_NED, backend=backend
    )
    position_err, attitude_err = errors(mujoco_trajectory(sim, times), ref)
    # The manoeuvre is not trivial: it turns, dives and changes speed.
    travelled_m = np.sum(np.linalg.norm(np.diff(ref[:, :3], axis=0), axis=1))
    assert np.ptp(ref[:, 5]) > 1.0 and np.ptp(ref[:, 2]) > 1.0 and travelled_m > 300
    assert position_err < POSITION_TOL_M, position_err
    assert attitude_err < ATTITUDE_TOL_RAD, attitude_err


class LaggedAddedMassSimulator(Simulator):
    """The UUV-Simulator approach: -M_A nu_dot with nu_dot from the previous call."""

    def _make_callback(self):
        params, body = self.params, self._body
        added = np.array(params.added_mass_tuple)
        previous = {"time": None, "nu": None, "nu_dot": np.zeros(6)}

        def callback(m, d):
            rot = d.xmat[body].reshape(3, 3)
            nu = frames.body_velocity_from_qvel(d.qvel[:6], rot)
            if previous["time"] is not None and d.time > previous["time"]:
                previous["nu_dot"] = (nu - previous["nu"]) / (d.time - previous["time"])
            previous["time"], previous["nu"] = d.time, nu
            full = hydrodynamics.body_acceleration(
                params, nu, rot, d.act[0], d.act[1], d.act[2], CURRENT_NED
            )
            # Everything but the added-mass inertia, then the lagged -M_A nu_dot.
            force = full * np.array(params.total_mass_tuple) - added * previous["nu_dot"]
            tau = hydrodynamics.rigid_body_solver_wrench(
                params, nu, rot, force / np.array(params.rigid_mass_tuple)
            )
            d.qfrc_passive[:3] += rot @ tau[:3]
            d.qfrc_passive[3:6] += tau[3:]

        return callback


class WorldFrameForceSimulator(Simulator):
    """Applies the body-frame force as if MuJoCo's linear qvel/qfrc were body-frame."""

    def _make_callback(self):
        params, body = self.params, self._body

        def callback(m, d):
            rot = d.xmat[body].reshape(3, 3)
            nu = frames.body_velocity_from_qvel(d.qvel[:6], rot)
            nu_dot = hydrodynamics.body_acceleration(
                params, nu, rot, d.act[0], d.act[1], d.act[2], CURRENT_NED
            )
            tau = hydrodynamics.rigid_body_solver_wrench(params, nu, rot, nu_dot)
            d.qfrc_passive[:6] += tau  # missing rot @ for the force

        return callback


@pytest.mark.parametrize("broken", [LaggedAddedMassSimulator, WorldFrameForceSimulator])
def test_reference_comparison_catches_broken_adapters(vehicle, reference, broken):
    times, ref = reference
    short = times[times <= 80.0]
    sim = broken(vehicle, control_period_s=CONTROL_S, current_ned_m_s=CURRENT_NED, backend="python")
    try:
        position_err, attitude_err = errors(mujoco_trajectory(sim, short, 80.0), ref)
    except SimulationDiverged:
        return  # diverging is breaking it too
    assert position_err > 100 * POSITION_TOL_M or attitude_err > 100 * ATTITUDE_TOL_RAD


def test_free_joint_frames_are_pinned():
    """MuJoCo free joint: qvel[:3] is the world-frame linear velocity, qvel[3:] body-frame."""
    vehicle = load_vehicle()
    data = mujoco.MjData(vehicle.model)
    data.qpos[3:7] = np.roll(Rotation.from_matrix(fossen_rotation(0.3, 0.2, 1.2)).as_quat(), 1)
    data.qvel[:6] = [0.5, 1.0, -0.2, 0.1, -0.3, 0.4]
    mujoco.mj_forward(vehicle.model, data)
    body = mujoco.mj_name2id(vehicle.model, mujoco.mjtObj.mjOBJ_BODY, "infante")
    rot = data.xmat[body].reshape(3, 3)
    np.testing.assert_allclose(rot, fossen_rotation(0.3, 0.2, 1.2), atol=1e-12)
    local, world = np.zeros(6), np.zeros(6)  # [angular, linear]
    mujoco.mj_objectVelocity(vehicle.model, data, mujoco.mjtObj.mjOBJ_BODY, body, local, 1)
    mujoco.mj_objectVelocity(vehicle.model, data, mujoco.mjtObj.mjOBJ_BODY, body, world, 0)
    np.testing.assert_allclose(world[3:], data.qvel[:3], atol=1e-12)  # linear: world
    np.testing.assert_allclose(local[:3], data.qvel[3:6], atol=1e-12)  # angular: body
    np.testing.assert_allclose(
        frames.body_velocity_from_qvel(data.qvel, rot),
        np.concatenate([local[3:], local[:3]]),
        atol=1e-12,
    )
