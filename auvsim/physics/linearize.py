"""Numerical linearisation of the MuJoCo step (with the hydrodynamics callback).

Centred finite differences of one ``mj_step`` give the discrete transition
``dx' = A_d dx + B_d du`` of MuJoCo's state ``[dq (tangent, 6), qvel (6), act (3)]``
(``mjd_transitionFD`` does the same but refuses the RK4 integrator). The continuous-time
matrices follow from the matrix logarithm, ``A_c = log(A_d) / dt``, which is exact for a
linear system and free of the O(dt) error of ``(A_d - I) / dt``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import scipy.linalg

from auvsim.physics.simulator import Simulator


@dataclass(frozen=True)
class Linearization:
    """Continuous-time linear model about the simulator's current state.

    State order: position (north, east, down [m]), rotation vector in the body frame [rad],
    Fossen's body velocity nu (u, v, w [m/s], p, q, r [rad/s]), actuator activations
    (rudder [rad], stern plane [rad], thrust [N]). Input order: the actuator commands.
    """

    a: np.ndarray
    b: np.ndarray
    timestep_s: float

    #: Index of each named quantity in the state vector (valid at zero roll/pitch/yaw,
    #: where world and body axes coincide).
    INDEX = {
        "north": 0, "east": 1, "down": 2, "roll": 3, "pitch": 4, "yaw": 5,
        "u": 6, "v": 7, "w": 8, "p": 9, "q": 10, "r": 11,
        "rudder": 12, "stern_plane": 13, "thrust": 14,
    }  # fmt: skip

    def block(self, rows, cols=None) -> np.ndarray:
        """Sub-matrix of ``a`` by state names, e.g. ``block(["v", "r", "yaw"])``."""
        cols = rows if cols is None else cols
        return self.a[np.ix_([self.INDEX[n] for n in rows], [self.INDEX[n] for n in cols])]


def linearize(sim: Simulator, eps: float = 1e-6) -> Linearization:
    """Linearise one physics step of ``sim`` about its current state (centred FD)."""
    model, data = sim.model, sim.data
    nv, na = model.nv, model.na
    n = 2 * nv + na
    scratch = mujoco.MjData(model)

    def step_from(dx: np.ndarray, du: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        mujoco.mj_copyData(scratch, model, data)
        mujoco.mj_integratePos(model, scratch.qpos, dx[:nv], 1.0)
        scratch.qvel[:] += dx[nv : 2 * nv]
        scratch.act[:] += dx[2 * nv :]
        scratch.ctrl[:] += du
        mujoco.mj_step(model, scratch)
        return scratch.qpos.copy(), np.concatenate([scratch.qvel, scratch.act])

    def difference(plus, minus) -> np.ndarray:
        dq = np.zeros(nv)
        mujoco.mj_differentiatePos(model, dq, 1.0, minus[0], plus[0])
        return np.concatenate([dq, plus[1] - minus[1]]) / (2 * eps)

    a_d = np.zeros((n, n))
    b_d = np.zeros((n, model.nu))
    with sim.hydrodynamics_installed():
        for i in range(n):
            dx = np.zeros(n)
            dx[i] = eps
            a_d[:, i] = difference(step_from(dx, 0.0), step_from(-dx, 0.0))
        for j in range(model.nu):
            du = np.zeros(model.nu)
            du[j] = eps
            b_d[:, j] = difference(step_from(0.0 * a_d[0], du), step_from(0.0 * a_d[0], -du))
    dt = sim.timestep_s
    a_c = np.real(scipy.linalg.logm(a_d)) / dt
    # For x' = A_d x + B_d u with u held over the step: B_d = (int_0^dt e^{A s} ds) B_c.
    integral = scipy.linalg.expm(np.block([[a_c, np.eye(n)], [np.zeros((n, 2 * n))]]) * dt)
    b_c = np.linalg.solve(integral[:n, n:], b_d)
    to_body = _to_body_velocity(data.xmat[sim._body].reshape(3, 3), data.qvel[:3], n)
    return Linearization(to_body @ a_c @ np.linalg.inv(to_body), to_body @ b_c, dt)


def _to_body_velocity(rot_nb: np.ndarray, velocity_world: np.ndarray, n: int) -> np.ndarray:
    """Map MuJoCo's (world) linear-velocity perturbation to Fossen's body one.

    With R = R0 (I + [dphi]x) (dphi: body rotation vector) and v_b = R^T v_w:
    dv_b = R0^T dv_w + v_b0 x dphi.
    """
    v_b0 = rot_nb.T @ velocity_world
    transform = np.eye(n)
    transform[6:9, 6:9] = rot_nb.T
    transform[6:9, 3:6] = [[0, -v_b0[2], v_b0[1]], [v_b0[2], 0, -v_b0[0]], [-v_b0[1], v_b0[0], 0]]
    return transform


def straight_flight(vehicle=None, speed_m_s: float = 2.0) -> Linearization:
    """Linearise in straight, level flight at ``speed_m_s`` [m/s] with the trim thrust."""
    from auvsim.physics.trim import trim_thrust_n

    sim = Simulator(vehicle)
    sim.reset(nu=(speed_m_s, 0, 0, 0, 0, 0), thrust_n=trim_thrust_n(sim.params, speed_m_s))
    return linearize(sim)
