"""Serret–Frenet guidance: eq. (10) against the geometry, the Lyapunov property of laws
(26)–(27) (docs/design.md §5), and kinematic convergence on the paper's three paths (§5.2)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.angles import wrap_angle
from controllers.guidance import (
    GuidanceError,
    PathFollower,
    check_lookahead,
    guidance_heading,
    path_frame_errors,
    serret_frenet_rates,
    update_rate,
)
from controllers.paths import (
    CirclePath,
    ExpressionPath,
    closest_parameter,
    paper_circle_path,
    paper_spline_path,
    paper_straight_path,
)

finite = dict(allow_nan=False, allow_infinity=False)


# ---------------------------------------------------------------- Lyapunov property
@settings(max_examples=500, deadline=None)
@given(
    x=st.floats(-500, 500, **finite),
    y=st.floats(-500, 500, **finite),
    u=st.floats(0.05, 5.0, **finite),
    v=st.floats(-1.5, 1.5, **finite),
    curvature=st.floats(-0.2, 0.2, **finite),
    psi_r=st.floats(-10.0, 10.0, **finite),
    lookahead=st.floats(0.5, 50.0, **finite),
)
def test_lyapunov_derivative_along_error_dynamics(x, y, u, v, curvature, psi_r, lookahead):
    # heading = guidance heading (26), target speed = update law (27), errors move by (10):
    # V = (x^2 + y^2)/2 must satisfy dV/dt = -U (x^2 + y^2)/sqrt(Xi^2 + x^2 + y^2) <= 0.
    psi = guidance_heading(psi_r, x, y, u, v, lookahead)
    s_dot = update_rate(x, y, u, v, lookahead)
    x_dot, y_dot = serret_frenet_rates(x, y, u, v, psi - psi_r, s_dot, curvature)
    v_dot = x * x_dot + y * y_dot
    speed = math.hypot(u, v)
    expected = -speed * (x * x + y * y) / math.sqrt(lookahead**2 + x * x + y * y)
    scale = speed * (abs(x) + abs(y)) * (1 + abs(curvature) * (abs(x) + abs(y)))
    assert v_dot == pytest.approx(expected, abs=1e-9 * scale + 1e-12)
    assert v_dot <= 1e-9 * scale + 1e-12


# ---------------------------------------------------------------- eq. (10) vs geometry
@pytest.mark.parametrize(
    "path", [paper_circle_path(), paper_spline_path()], ids=["circle", "spline"]
)
def test_error_kinematics_match_the_geometry(path):
    # Move a vehicle with body velocity (u, v) at yaw psi and the target at arc speed sdot;
    # the finite-difference rate of path_frame_errors must equal eq. (10). This pins the
    # rotation direction, the sign of y and the meaning of p_c (per unit arc length).
    rng = np.random.default_rng(7)
    for _ in range(20):
        s0 = rng.uniform(20, 380)
        pos0 = path.position(s0) + np.array([*rng.uniform(-30, 30, 2), 0.0])
        psi, u, v, sdot = rng.uniform(-np.pi, np.pi), 2.0, rng.uniform(-0.3, 0.3), 1.7
        vel = np.array(
            [u * math.cos(psi) - v * math.sin(psi), u * math.sin(psi) + v * math.cos(psi), 0]
        )

        def errors(t, s0=s0, pos0=pos0, vel=vel, sdot=sdot):
            # parameter rate = arc rate / planar speed (second order in t is enough here)
            s = s0 + t * sdot / path.planar_speed(s0)
            pt = path.point(s)
            return np.array(path_frame_errors(pos0 + vel * t, pt.position_ned_m, pt.psi_r_rad)[:2])

        h = 1e-4
        numeric = (errors(h) - errors(-h)) / (2 * h)
        pt = path.point(s0)
        x, y = errors(0.0)
        analytic = serret_frenet_rates(x, y, u, v, psi - pt.psi_r_rad, sdot, pt.curvature_1_m)
        np.testing.assert_allclose(numeric, analytic, rtol=1e-5, atol=1e-6)


def test_path_frame_errors_signs():
    # path heading east (psi_r = pi/2) through the origin; a vehicle 1 m south and 2 m east
    # is 2 m ahead (x) and 1 m to starboard (y > 0) of the target; 3 m deeper.
    x, y, z = path_frame_errors([-1.0, 2.0, 8.0], [0.0, 0.0, 5.0], math.pi / 2)
    assert (x, y, z) == pytest.approx((2.0, 1.0, 3.0))


def test_guidance_and_update_law_values():
    # eq. (26): vehicle 10 m to starboard, Xi = 10, v = 0 -> steer 45° to port of the path
    assert guidance_heading(0.3, 0.0, 10.0, 2.0, 0.0, 10.0) == pytest.approx(0.3 - math.pi / 4)
    # sideslip compensation: - atan(v/u)
    assert guidance_heading(0.0, 0.0, 0.0, 2.0, 0.2, 10.0) == pytest.approx(-math.atan(0.1))
    # eq. (27): on the path the target moves at the vehicle's speed U
    assert update_rate(0.0, 0.0, 2.0, 0.5, 10.0) == pytest.approx(math.hypot(2.0, 0.5))
    # far ahead of the target (x >> Xi) it moves at almost 2U; far behind almost 0
    assert update_rate(1e4, 0.0, 2.0, 0.0, 10.0) == pytest.approx(4.0, rel=1e-5)
    assert update_rate(-1e4, 0.0, 2.0, 0.0, 10.0) == pytest.approx(0.0, abs=1e-5)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "ten", True])
def test_lookahead_must_be_positive_and_named(bad):
    with pytest.raises(GuidanceError, match=r"guidance\.lookahead_m"):
        check_lookahead(bad)
    with pytest.raises(GuidanceError, match=r"guidance\.lookahead_m"):
        PathFollower(paper_circle_path(), bad)
    with pytest.raises(GuidanceError, match=r"lookahead_m"):
        update_rate(0.0, 0.0, 2.0, 0.0, bad)


def test_wrap_angle():
    assert wrap_angle(3 * math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    np.testing.assert_allclose(wrap_angle(np.array([0.1, 2 * math.pi + 0.1])), [0.1, 0.1])


# ---------------------------------------------------------------- PathFollower
def test_follower_integration_scheme_is_documented_euler():
    # circle flown with w = 2/R: planar speed 2 per unit s, so the parameter advances at
    # half the arc-length rate of eq. (27), using the rate of the previous call.
    path = CirclePath(100.0, angular_rate_rad=0.02)
    f = PathFollower(path, 10.0, s0=5.0)
    first = f(0.0, path.position(5.0) + [0.0, 0.0, 0.0], 2.0, 0.0)
    assert f.s_r == 5.0 and first.s_dot_m_s == pytest.approx(2.0)
    second = f(0.5, path.position(5.0), 2.0, 0.0)
    assert second.s_r == pytest.approx(5.0 + 0.5 * first.s_dot_m_s / 2.0)
    with pytest.raises(GuidanceError, match="backwards"):
        f(0.2, path.position(5.0), 2.0, 0.0)
    f.reset()
    assert f.s_r == 5.0
    f.reset(s0=7.0)
    assert f(10.0, [0, 0, 0], 2.0, 0.0).s_r == 7.0


def test_follower_output_on_the_path_and_depth():
    path = paper_circle_path()
    f = PathFollower(path, 10.0)
    out = f(0.0, [100.0, 0.0, 32.0], 2.0, 0.0)
    assert out.x_err_m == pytest.approx(0) and out.y_err_m == pytest.approx(0)
    assert out.z_err_m == pytest.approx(2.0) and out.z_d_m == 30.0
    assert out.psi_d_rad == pytest.approx(math.pi / 2)
    assert out.curvature_1_m == pytest.approx(0.01)
    assert not f.at_end


def _fly(path, start, duration_s, dt=0.1, u=2.0, lookahead=10.0):
    """Unicycle with heading = psi_D (no vehicle dynamics), forward Euler at dt."""
    f = PathFollower(path, lookahead)
    p = np.array(start, dtype=float)
    rows = []
    for k in range(int(round(duration_s / dt)) + 1):
        g = f(k * dt, p, u, 0.0)
        rows.append((k * dt, math.hypot(g.x_err_m, g.y_err_m), g.z_err_m))
        p[:2] += dt * u * np.array([math.cos(g.psi_d_rad), math.sin(g.psi_d_rad)])
    return np.array(rows), p, f


@pytest.mark.parametrize(
    ("path", "start", "converged_by_s", "duration_s"),
    [
        # measured with this loop: error < 0.5 m from 34 s, 23 s and 63 s on respectively
        (paper_straight_path(), (-30.0, 30.0, 0.0), 45.0, 150.0),
        (paper_spline_path(), (20.0, -10.0, 0.0), 35.0, 190.0),
        (paper_circle_path(), (0.0, 0.0, 30.0), 80.0, 200.0),
    ],
    ids=["straight", "spline", "circle"],
)
def test_kinematic_loop_converges_on_each_paper_path(path, start, converged_by_s, duration_s):
    rows, final_pos, follower = _fly(path, start, duration_s)
    t, err = rows[:, 0], rows[:, 1]
    assert err[0] > 10.0  # it really starts off the path
    assert np.all(err[t >= converged_by_s] < 0.5)
    assert np.all(np.abs(rows[:, 2]) < 1e-12)  # depth stays on the path's depth
    assert not follower.at_end
    # independent of the follower's own errors: distance to the nearest path point
    s_near = closest_parameter(path, final_pos, s_range=(0.0, follower.s_r + 50.0))
    assert np.linalg.norm(path.position(s_near)[:2] - final_pos[:2]) < 0.5


def test_guidance_does_not_depend_on_the_parametrisation():
    # the same circle with s as arc length and with s = arc/2: identical vehicle tracks
    a = CirclePath(100.0, depth_m=30.0)
    b = ExpressionPath("100*cos(0.02*s)", "100*sin(0.02*s)", "30", s_range=(0, 1000))
    _, pa, fa = _fly(a, (0.0, 0.0, 30.0), 60.0)
    _, pb, fb = _fly(b, (0.0, 0.0, 30.0), 60.0)
    np.testing.assert_allclose(pa, pb, atol=1e-8)
    assert fb.s_r == pytest.approx(fa.s_r / 2)
