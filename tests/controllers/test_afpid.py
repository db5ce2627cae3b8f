"""AFPID: rule tables of the cited source, Mamdani inference on hand-computable inputs,
the lookup against the exact inference, and closed loops on linear plants."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.linalg import expm

from controllers.afpid import (
    DELTA_KD_RULES,
    DELTA_KI_RULES,
    DELTA_KP_RULES,
    INFANTE_DEPTH_DEFAULTS,
    INFANTE_YAW_DEFAULTS,
    AdaptiveFuzzyPID,
    AFPIDDepth,
    AFPIDYaw,
    FuzzyGainSchedule,
    mamdani_inference,
    membership,
)

# ---------------------------------------------------------------- rule tables
# Liu Jinkun's fuzzpid example encodes rules as [e ec kp ki kd weight and] with levels
# 1..7 = NB..PB. Rows copied from that rule list (every e row at a few ec columns):
LIU_RULES = [
    (1, 1, 7, 1, 5), (1, 4, 6, 2, 1), (1, 7, 4, 4, 5),
    (2, 2, 7, 1, 3), (2, 7, 3, 4, 4),
    (3, 3, 6, 3, 2), (3, 6, 3, 5, 3),
    (4, 1, 6, 2, 4), (4, 4, 4, 4, 3), (4, 7, 2, 6, 4),
    (5, 2, 5, 3, 4), (5, 7, 2, 7, 4),
    (6, 1, 5, 4, 7), (6, 2, 4, 4, 5), (6, 7, 1, 7, 7),
    (7, 1, 4, 4, 7), (7, 5, 2, 6, 5), (7, 7, 1, 7, 7),
]  # fmt: skip


@pytest.mark.parametrize("rule", LIU_RULES)
def test_rule_tables_match_the_cited_rule_list(rule):
    e, ec, kp, ki, kd = rule
    assert DELTA_KP_RULES[e - 1, ec - 1] == kp - 4
    assert DELTA_KI_RULES[e - 1, ec - 1] == ki - 4
    if (e, ec) == (6, 2):
        # the one documented difference: the printed table (which we follow) has NS,
        # the MATLAB rule list has PS (level 5)
        assert kd == 5 and DELTA_KD_RULES[5, 1] == -1
    else:
        assert DELTA_KD_RULES[e - 1, ec - 1] == kd - 4


def test_rule_table_structure():
    for table in (DELTA_KP_RULES, DELTA_KI_RULES, DELTA_KD_RULES):
        assert table.shape == (7, 7) and set(np.unique(table)) <= set(range(-3, 4))
    # dKp falls and dKi rises monotonically along both e and ec
    assert np.all(np.diff(DELTA_KP_RULES, axis=0) <= 0) and np.all(
        np.diff(DELTA_KP_RULES, axis=1) <= 0
    )
    assert np.all(np.diff(DELTA_KI_RULES, axis=0) >= 0) and np.all(
        np.diff(DELTA_KI_RULES, axis=1) >= 0
    )
    # centre: e = ec = ZO leaves Kp and Ki alone and lowers Kd a little (NS)
    assert DELTA_KP_RULES[3, 3] == 0 and DELTA_KI_RULES[3, 3] == 0 and DELTA_KD_RULES[3, 3] == -1
    # the e = ZO rows of dKp and dKi are odd in ec; the e = PS row of dKd is all ZO
    assert np.array_equal(DELTA_KP_RULES[3], -DELTA_KP_RULES[3, ::-1])
    assert np.array_equal(DELTA_KI_RULES[3], -DELTA_KI_RULES[3, ::-1])
    assert np.all(DELTA_KD_RULES[4] == 0)
    # dKi is odd under (e, ec) -> (-e, -ec) except at the two ends of the NS/PS rows
    odd = DELTA_KI_RULES == -DELTA_KI_RULES[::-1, ::-1]
    assert (~odd).sum() == 2 and not odd[2, 6] and not odd[4, 0]


# ---------------------------------------------------------------- inference
def test_memberships_are_a_partition_of_unity():
    x = np.linspace(-5, 5, 1001)
    mu = membership(x)
    np.testing.assert_allclose(mu.sum(axis=-1), 1.0)
    np.testing.assert_allclose(membership(0.25), [0, 0, 0, 0.75, 0.25, 0, 0])
    np.testing.assert_allclose(membership(-7.0), [1, 0, 0, 0, 0, 0, 0])  # NB shoulder


@pytest.mark.parametrize(
    ("E", "EC", "expected"),
    [
        # one rule (ZO, ZO) at full strength: centroids of ZO, ZO, NS triangles
        (0.0, 0.0, (0.0, 0.0, -1.0)),
        # one rule (PB, PB): NB, PB, PB on the [-3, 3] universe are half triangles whose
        # centroids are -3 + 1/3 and 3 - 1/3
        (3.0, 3.0, (-8 / 3, 8 / 3, 8 / 3)),
        (5.0, 9.0, (-8 / 3, 8 / 3, 8 / 3)),  # inputs clip to the universe
        # rules (ZO, ZO) and (PS, ZO) both at 0.5: dKp = max of ZO and NS triangles clipped
        # at 0.5, symmetric about -0.5; dKi: ZO and PS -> +0.5; dKd: NS and ZO -> -0.5
        (0.5, 0.0, (-0.5, 0.5, -0.5)),
        # (NM, NM) = PB, NB, NS: centroids 8/3, -8/3, -1
        (-2.0, -2.0, (8 / 3, -8 / 3, -1.0)),
    ],
)
def test_defuzzified_output_on_hand_computable_inputs(E, EC, expected):
    np.testing.assert_allclose(mamdani_inference(E, EC), expected, atol=1e-4)


def _brute_force(E, EC, n=20001):
    """All 49 rules, textbook Mamdani, fine grid: an independent reference."""
    y = np.linspace(-3, 3, n)
    tri = lambda x, c: max(0.0, 1.0 - abs(min(3.0, max(-3.0, x)) - c))  # noqa: E731
    out = []
    for table in (DELTA_KP_RULES, DELTA_KI_RULES, DELTA_KD_RULES):
        agg = np.zeros_like(y)
        for i, j in itertools.product(range(7), range(7)):
            w = min(tri(E, i - 3), tri(EC, j - 3))
            if w > 0:
                agg = np.maximum(agg, np.minimum(w, np.maximum(0, 1 - np.abs(y - table[i, j]))))
        out.append(float(np.trapezoid(agg * y, y) / np.trapezoid(agg, y)))
    return np.array(out)


def test_active_rule_inference_equals_the_49_rule_brute_force():
    rng = np.random.default_rng(3)
    points = np.vstack([rng.uniform(-3.5, 3.5, (25, 2)), [[1.0, -2.0], [2.9, -2.99]]])
    for E, EC in points:
        np.testing.assert_allclose(mamdani_inference(E, EC), _brute_force(E, EC), atol=2e-4)


def test_lookup_table_against_exact_inference():
    schedule = FuzzyGainSchedule()
    # on the nodes it is the inference itself (built with a 301-point output universe)
    for E, EC in [(-3, -3), (0.05, -1.25), (2.5, 3.0)]:
        np.testing.assert_allclose(
            schedule(E, EC), mamdani_inference(E, EC, n_output=301), atol=1e-12
        )
        np.testing.assert_allclose(schedule(E, EC), mamdani_inference(E, EC), atol=1e-3)
    # between nodes: bilinear error bounded (the min-AND surface has kinks; measured 0.046
    # of the normalised range +-8/3, i.e. < 2 % of dK_max)
    rng = np.random.default_rng(0)
    pts = rng.uniform(-3, 3, (2000, 2))
    exact = mamdani_inference(pts[:, 0], pts[:, 1])
    approx = np.array([schedule(a, b) for a, b in pts])
    assert np.abs(exact - approx).max() < 0.06
    assert np.abs(exact - approx).mean() < 0.005


# ---------------------------------------------------------------- PID mechanics
def _cfg(**changes):
    return replace(INFANTE_YAW_DEFAULTS, **changes)


def test_gains_are_base_plus_scaled_fuzzy_increments():
    c = _cfg()
    pid = AdaptiveFuzzyPID(c)
    e, ec = 0.25 * c.e_full / 3, 0.0  # normalised E = k_e e = 0.25, EC = 0
    pid.step(0.0, e, ec)
    d = mamdani_inference(0.25, 0.0, n_output=301)  # the table is built on 301 points
    expected = (c.kp0 + c.delta_kp_max / 3 * d[0], c.ki0 + c.delta_ki_max / 3 * d[1],
                c.kd0 + c.delta_kd_max / 3 * d[2])  # fmt: skip
    np.testing.assert_allclose(pid.gains, expected, rtol=1e-12)


def test_command_sign_saturation_and_conditional_integration():
    c = _cfg(ki0=0.5, delta_ki_max=0.0)
    yaw = AFPIDYaw(c)
    # x = [v, r, psi - psi_d]: psi below psi_d by 0.05 rad -> negative rudder (C_Ndr < 0)
    assert yaw(0.0, np.array([0.0, 0.0, -0.05])) < 0
    yaw.reset()
    # a huge error saturates at -limit and the integral is frozen (anti-windup)
    for k in range(50):
        cmd = yaw(0.1 * k, np.array([0.0, 0.0, -3.0]))
        assert cmd == -c.limit_rad
    assert yaw.integral == 0.0
    # an error of the other sign while saturated low is integrated
    # a large negative integral saturates high; an error pushing further (e < 0) is not
    # integrated, one pulling back (e > 0) is
    yaw.integral = -10.0
    assert yaw(5.0, np.array([0.0, 0.0, 0.01])) == c.limit_rad
    assert yaw.integral == -10.0
    assert yaw(5.1, np.array([0.0, 0.0, -0.01])) == c.limit_rad
    assert yaw.integral == pytest.approx(-10.0 + 0.01 * 0.1)


def test_yaw_error_is_wrapped_and_derivative_modes():
    yaw = AFPIDYaw()
    a = yaw(0.0, np.array([0.0, 0.0, 2 * math.pi - 0.1]))
    yaw.reset()
    b = yaw(0.0, np.array([0.0, 0.0, -0.1]))
    assert a == pytest.approx(b)
    # "difference": ec from consecutive errors, (e1 - e0)/dt = (0.12 - 0.1)/0.1 = 0.2
    diff, explicit = AdaptiveFuzzyPID(_cfg()), AdaptiveFuzzyPID(_cfg())
    assert diff.step(0.0, 0.1, None) == explicit.step(0.0, 0.1, 0.0)
    assert diff.step(0.1, 0.12, None) == pytest.approx(explicit.step(0.1, 0.12, 0.2), rel=1e-12)
    assert explicit.step(0.2, 0.12, 0.0) != pytest.approx(explicit.step(0.3, 0.12, 0.5))
    with pytest.raises(ValueError, match="backwards"):
        diff.step(0.05, 0.1, None)


def test_integral_band_separates_the_integral():
    pid = AdaptiveFuzzyPID(replace(INFANTE_DEPTH_DEFAULTS, integral_band=0.5))
    pid.step(0.0, 3.0, 0.0)
    pid.step(1.0, 3.0, 0.0)
    assert pid.integral == 0.0
    pid.step(2.0, 0.2, 0.0)
    assert pid.integral == pytest.approx(0.2)


@pytest.mark.parametrize(
    ("field", "value"),
    [("e_full", 0.0), ("ec_full", -1.0), ("limit_rad", 0.0), ("kp0", -1.0),
     ("delta_kd_max", float("nan")), ("output_sign", 2.0), ("integral_band", 0.0)],
)  # fmt: skip
def test_bad_config_names_the_field(field, value):
    with pytest.raises(ValueError, match=rf"afpid\.{field}"):
        _cfg(**{field: value})


def test_bad_derivative_mode():
    with pytest.raises(ValueError, match="afpid.derivative"):
        AFPIDYaw(derivative="central")


# ---------------------------------------------------------------- closed loops
def _zoh(A, B, dt):
    n, m = A.shape[0], B.shape[1]
    M = expm(np.block([[A, B], [np.zeros((m, n + m))]]) * dt)
    return M[:n, :n], M[:n, n:]


# Paper §4 at u = 2 m/s: F_s and G_s2 (x = [v, r, psi]), plus the 0.2 s first-order fin
# servo of model/infante.xml; control step 0.1 s, zero-order hold.
F_S = np.array([[-0.1790, -0.9091, 0.0], [-0.4070, -0.8526, 0.0], [0.0, 1.0, 0.0]])
G_S2 = np.array([0.1187, -0.3178, 0.0])
SERVO_TAU_S, DT_S = 0.2, 0.1


def _yaw_plant():
    A = np.zeros((4, 4))
    A[:3, :3], A[:3, 3], A[3, 3] = F_S, G_S2, -1 / SERVO_TAU_S
    B = np.zeros((4, 1))
    B[3, 0] = 1 / SERVO_TAU_S
    return _zoh(A, B, DT_S)


@pytest.mark.parametrize("step_deg", [30.0, -30.0])
@pytest.mark.parametrize("derivative", ["rate", "difference"])
def test_yaw_step_settles_on_the_linear_model(step_deg, derivative):
    Ad, Bd = _yaw_plant()
    ctrl = AFPIDYaw(derivative=derivative)
    psi_d = math.radians(step_deg)
    x = np.zeros(4)
    t_hist, psi_hist, cmd_hist = [], [], []
    for k in range(int(150 / DT_S)):
        cmd = ctrl(k * DT_S, np.array([x[0], x[1], x[2] - psi_d]))
        t_hist.append(k * DT_S)
        psi_hist.append(x[2])
        cmd_hist.append(cmd)
        x = Ad @ x + Bd[:, 0] * cmd
    t, psi = np.array(t_hist), np.degrees(psi_hist) * np.sign(step_deg)
    # measured: within 2 % (0.6°) from ~19 s on, overshoot ~5.5° (INFANTE_YAW_DEFAULTS)
    assert np.all(np.abs(psi[t >= 30.0] - 30.0) < 0.6)
    assert psi.max() - 30.0 < 8.0
    assert np.abs(cmd_hist).max() <= INFANTE_YAW_DEFAULTS.limit_rad + 1e-12
    assert np.all(np.isfinite(ctrl.gains)) and min(ctrl.gains) >= 0


def test_open_loop_yaw_plant_is_unstable_so_the_loop_does_work():
    # docs/design.md §3: eigenvalues +0.1795, -1.2111 of the sway/yaw block
    ev = np.sort(np.linalg.eigvals(F_S[:2, :2]).real)
    np.testing.assert_allclose(ev, [-1.2111, 0.1795], atol=1e-4)


def test_depth_step_settles_on_the_linearised_diving_plane():
    # Linearisation of auvsim/hydrodynamics.py's diving plane at u = 2 m/s with the
    # (assumed) coefficients of model/infante.xml, read from the model itself.
    from auvsim.physics.vehicle import load_vehicle

    p = load_vehicle().params
    c, u = p.coefficients, 2.0
    mz, iy = c["m_minus_Z_wdot_kg"], c["Iy_minus_M_qdot_kg_m2"]
    bg = -p.r_cb_m[2]  # centre of buoyancy above G [m]
    A = np.zeros((5, 5))  # x = [w, q, theta, z, stern]
    A[0, :] = [c["C_Zw"] * u / mz, c["C_Zq"] * u / mz, 0, 0, c["C_Zds"] * u * u / mz]
    A[1, :] = [c["C_Mw"] * u / iy, c["C_Mq"] * u / iy, -p.buoyancy_n * bg / iy, 0,
               c["C_Mds"] * u * u / iy]  # fmt: skip
    A[2, 1], A[3, 0], A[3, 2], A[4, 4] = 1.0, 1.0, -u, -1 / SERVO_TAU_S
    B = np.zeros((5, 1))
    B[4, 0] = 1 / SERVO_TAU_S
    Ad, Bd = _zoh(A, B, DT_S)
    ctrl = AFPIDDepth(speed_m_s=u)
    z_d, x = 10.0, np.zeros(5)
    t_hist, z_hist, theta_hist = [], [], []
    for k in range(int(200 / DT_S)):
        cmd = ctrl(k * DT_S, np.array([x[0], x[1], x[2], x[3] - z_d]))
        t_hist.append(k * DT_S)
        z_hist.append(x[3])
        theta_hist.append(x[2])
        x = Ad @ x + Bd[:, 0] * cmd
    t, z = np.array(t_hist), np.array(z_hist)
    # measured: within 0.2 m from ~68 s on, pitch <= 18°
    assert np.all(np.abs(z[t >= 100.0] - z_d) < 0.2)
    assert np.degrees(np.abs(theta_hist).max()) < 25.0
