"""Paths: angles and curvature against closed forms and finite differences, user strings
against the built-in kinds, and the errors for bad definitions (paper §5.2, docs/design.md §5)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from controllers.path_expressions import S, parse_path_expression
from controllers.paths import (
    PAPER_SPLINE_S_RANGE,
    CirclePath,
    ExpressionPath,
    PathError,
    PolynomialPath,
    StraightPath,
    closest_parameter,
    paper_circle_path,
    paper_spline_path,
    paper_straight_path,
    path_from_spec,
)


def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


# ---------------------------------------------------------------- closed forms
def test_paper_circle_angle_and_curvature_are_the_closed_form():
    # x = 100 cos(0.01 s), y = 100 sin(0.01 s) (paper §5.2.3): the tangent is
    # (-sin, cos)(0.01 s), so psi_r = 0.01 s + pi/2, s is arc length, curvature 1/R = 0.01
    # (clockwise seen from above in NED: north -> east).
    path = paper_circle_path()
    s = np.linspace(0.0, 1500.0, 301)
    np.testing.assert_allclose(wrap(path.path_angle(s) - (0.01 * s + np.pi / 2)), 0, atol=1e-12)
    np.testing.assert_allclose(path.curvature(s), 0.01, rtol=1e-12)
    np.testing.assert_allclose(path.path_angle_rate(s), 0.01, rtol=1e-12)
    np.testing.assert_allclose(path.planar_speed(s), 1.0, rtol=1e-12)
    np.testing.assert_allclose(path.depth(s), 30.0)
    np.testing.assert_allclose(path.flight_path_angle(s), 0.0, atol=0)
    np.testing.assert_allclose(path.position(0.0), [100.0, 0.0, 30.0])


def test_anticlockwise_circle_has_negative_curvature_and_parameter_scaling():
    R = 50.0
    ccw = CirclePath(R, angular_rate_rad=-1 / R)
    np.testing.assert_allclose(ccw.curvature(np.linspace(0, 300, 7)), -1 / R, rtol=1e-12)
    # a non-arc-length parameter (w = 2/R): d psi/ds doubles, the curvature does not
    fast = CirclePath(R, angular_rate_rad=2 / R)
    assert fast.path_angle_rate(1.0) == pytest.approx(2 / R)
    assert fast.curvature(1.0) == pytest.approx(1 / R)
    assert fast.planar_speed(1.0) == pytest.approx(2.0)


def test_straight_path_angle_constant_and_zero_curvature():
    a = math.radians(-120.0)
    path = StraightPath(a, (5.0, -3.0, 12.0), s_range=(0, 100))
    s = np.linspace(-50, 150, 9)
    np.testing.assert_allclose(path.path_angle(s), a, atol=1e-15)
    np.testing.assert_allclose(path.curvature(s), 0.0, atol=0)
    np.testing.assert_allclose(
        path.position(10.0), [5 + 10 * math.cos(a), -3 + 10 * math.sin(a), 12.0], atol=1e-12
    )


def test_spline_angle_and_curvature_match_finite_differences_of_positions():
    # independent: psi_r from the chord of positions, curvature as d psi / d(arc length)
    path = paper_spline_path()
    s = np.linspace(5.0, 395.0, 79)
    h = 1e-3
    p_minus, p_plus = path.position(s - h), path.position(s + h)
    chord = p_plus - p_minus
    np.testing.assert_allclose(path.path_angle(s), np.arctan2(chord[:, 1], chord[:, 0]), atol=1e-8)
    h2 = 1e-2
    dpsi = wrap(path.path_angle(s + h2) - path.path_angle(s - h2))
    arc = np.hypot(*(path.position(s + h2) - path.position(s - h2))[:, :2].T)
    np.testing.assert_allclose(path.curvature(s), dpsi / arc, rtol=1e-5, atol=1e-9)


def test_paper_spline_has_the_documented_shape():
    # the numbers stated next to PAPER_SPLINE_Y_COEFFS in controllers/paths.py
    path = paper_spline_path()
    s = np.linspace(*PAPER_SPLINE_S_RANGE, 40001)
    np.testing.assert_allclose(path.position(0.0), [0, 0, 0], atol=0)
    np.testing.assert_allclose(path.position(400.0)[:2], [400, 0], atol=1e-9)
    assert path.path_angle(0.0) == pytest.approx(math.pi / 4)
    assert path.path_angle(200.0) == pytest.approx(math.atan(-0.5))
    y = path.position(s)[:, 1]
    assert y.max() == pytest.approx(38.49, abs=0.01) and y.min() == pytest.approx(-38.49, abs=0.01)
    assert 1 / np.abs(path.curvature(s)).max() > 100.0  # radius >= 100 m everywhere
    assert math.hypot(20, -10) == pytest.approx(22.36, abs=0.01)  # start to path origin


def test_point_bundles_the_same_numbers():
    path = paper_spline_path(depth_m=7.0)
    pt = path.point(123.4)
    assert pt.psi_r_rad == pytest.approx(path.path_angle(123.4), abs=1e-15)
    assert pt.curvature_1_m == pytest.approx(path.curvature(123.4), rel=1e-12)
    assert pt.planar_speed == pytest.approx(path.planar_speed(123.4), rel=1e-12)
    np.testing.assert_allclose(pt.position_ned_m, path.position(123.4))
    assert pt.position_ned_m[2] == 7.0


def test_flight_path_angle_of_a_descending_helix():
    # z increasing (going down) at 0.1 m per m of horizontal arc: gamma = -atan(0.1)
    helix = ExpressionPath("50*cos(s/50)", "50*sin(s/50)", "0.1*s", s_range=(0, 300))
    np.testing.assert_allclose(helix.flight_path_angle(np.array([0.0, 100.0])), -math.atan(0.1))
    assert helix.depth_slope(10.0) == pytest.approx(0.1)


# ---------------------------------------------------------------- user strings
def test_user_circle_string_equals_builtin_circle():
    builtin = paper_circle_path()
    user = ExpressionPath("100*cos(0.01*s)", "100*sin(0.01*s)", "30", s_range=(0, 2000 * math.pi))
    s = np.linspace(0, 2000 * math.pi, 517)
    for name in ("position", "tangent", "path_angle", "curvature", "planar_speed", "depth"):
        np.testing.assert_allclose(
            getattr(user, name)(s), getattr(builtin, name)(s), atol=1e-10, err_msg=name
        )


def test_user_spline_string_with_caret_equals_polynomial_path():
    builtin = paper_spline_path()
    user = ExpressionPath("s", "s - 0.0075*s^2 + 1.25e-5*s^3", 0, s_range=PAPER_SPLINE_S_RANGE)
    s = np.linspace(0, 400, 101)
    np.testing.assert_allclose(user.position(s), builtin.position(s), atol=1e-9)
    np.testing.assert_allclose(user.curvature(s), builtin.curvature(s), rtol=1e-9, atol=1e-15)


def test_parse_accepts_the_sympify_arithmetic_subset():
    e = parse_path_expression("2*pi + sqrt(s)^2 - atan2(1, 1) + abs(-s) + E**0")
    assert float(e.subs(S, 4.0)) == pytest.approx(2 * math.pi + 4 - math.pi / 4 + 4 + 1)
    assert float(parse_path_expression(3.5)) == 3.5


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("sin(s", "cannot parse"),
        ("cos(t)", "unknown symbol 't'"),
        ("s + x", "unknown symbol 'x'"),
        ("__import__('os').system('echo pwned')", "unsupported syntax"),
        ("open('/tmp/f', 'w')", "unknown function 'open'"),
        ("s.real", "unsupported syntax Attribute"),
        ("lambda: 1", "unsupported syntax"),
        ("[s, s]", "unsupported syntax"),
        ("9**9**9", "exponent"),
        ("sin(s, s)", "takes 1 argument"),
        ("", "empty"),
        ("1/0", "not a finite"),
    ],
)
def test_bad_expressions_name_the_field(text, needle):
    with pytest.raises(PathError, match=re.escape(needle)) as info:
        ExpressionPath("s", text, s_range=(0, 10), field="scenario.path")
    assert str(info.value).startswith("scenario.path.y: ")


def test_builtin_names_are_not_reachable():
    # names that sympify would resolve (or eval would run) are rejected before any evaluation
    for text in ("S", "N(s)", "I*s", "Symbol('x')", "exec('1')"):
        with pytest.raises(PathError, match=r"^path\.x: "):
            parse_path_expression(text, "path.x")


# ---------------------------------------------------------------- degenerate paths
def _where(message: str) -> float:
    return float(re.search(r"near s = ([-0-9.e+]+)", message).group(1))


def test_degenerate_user_path_says_where():
    # x = (s - 0.3)^2, y = (s - 0.3)^3: the tangent is zero at s = 0.3 exactly (a cusp)
    with pytest.raises(PathError, match=r"^path: degenerate") as info:
        ExpressionPath("(s-0.3)**2", "(s-0.3)**3", s_range=(0, 1))
    assert _where(str(info.value)) == pytest.approx(0.3, abs=1e-6)


def test_degenerate_point_between_grid_nodes_is_found():
    s0 = 0.123456789  # not a node of the 20001-point grid on [0, 1]
    with pytest.raises(PathError) as info:
        PolynomialPath([s0**2, -2 * s0, 1.0], [-(s0**3), 3 * s0**2, -3 * s0, 1.0], s_range=(0, 1))
    assert _where(str(info.value)) == pytest.approx(s0, abs=1e-6)


def test_constant_path_is_degenerate_and_nondegenerate_range_passes():
    with pytest.raises(PathError, match="degenerate"):
        PolynomialPath([1.0], [2.0], s_range=(0, 10))
    # the cusp path is fine on a range that excludes the cusp
    ExpressionPath("(s-0.3)**2", "(s-0.3)**3", s_range=(0.5, 1))


def test_non_finite_path_names_the_coordinate():
    with pytest.raises(PathError, match=r"^path\.z: z\(s\) is not finite at s = -1"):
        ExpressionPath("s", "s", "log(s)", s_range=(-1, 1))


@pytest.mark.parametrize(
    ("build", "needle"),
    [
        (lambda: CirclePath(0.0), "path.radius_m = 0.0"),
        (lambda: CirclePath(10.0, angular_rate_rad=0.0), "path.angular_rate_rad"),
        (lambda: CirclePath(10.0, center_ned_m=(1.0,)), "path.center_ned_m"),
        (lambda: StraightPath(float("nan")), "path.angle_rad"),
        (lambda: PolynomialPath([0, 1], [0, 1], s_range=(5, 5)), "path.s_range"),
        (lambda: ExpressionPath("s", "s", s_range=None), "path.s_range"),
        (lambda: PolynomialPath([], [0, 1], s_range=(0, 1)), "path.x"),
    ],
)
def test_bad_builtin_parameters_name_the_field(build, needle):
    with pytest.raises(PathError, match=re.escape(needle)):
        build()


# ---------------------------------------------------------------- specs and helpers
def test_path_from_spec_builds_every_kind():
    straight = path_from_spec({"kind": "straight", "angle_deg": 45, "start_ned_m": [0, 0]})
    assert straight.path_angle(3.0) == pytest.approx(math.pi / 4)
    spline = path_from_spec(
        {"kind": "spline", "x": [0, 1], "y": [0, 1, -0.0075, 1.25e-5], "s_range": [0, 400]}
    )
    assert spline.curvature(60.0) == pytest.approx(paper_spline_path().curvature(60.0))
    circle = path_from_spec({"kind": "circle", "radius_m": 100, "depth_m": 30})
    assert circle.curvature(1.0) == pytest.approx(0.01)
    user = path_from_spec(
        {"kind": "expression", "x": "100*cos(0.01*s)", "y": "100*sin(0.01*s)", "z": "30",
         "s_range": [0, 628]}
    )  # fmt: skip
    np.testing.assert_allclose(user.position(5.0), circle.position(5.0), atol=1e-12)


@pytest.mark.parametrize(
    ("spec", "needle"),
    [
        ({"kind": "zigzag"}, "path.kind = 'zigzag'"),
        ({}, "path.kind: missing"),
        ({"kind": "straight"}, "path.angle_deg: missing"),
        ({"kind": "circle", "radius_m": "big"}, "path.radius_m = 'big'"),
        ({"kind": "spline", "x": [0, 1], "y": [0, 1]}, "path.s_range: missing"),
        ({"kind": "expression", "x": "s", "y": "q", "s_range": [0, 1]}, "path.y: unknown symbol"),
    ],
)
def test_path_from_spec_errors_name_the_key(spec, needle):
    with pytest.raises(PathError, match=re.escape(needle)):
        path_from_spec(spec)


def test_closest_parameter_on_circle_and_line():
    circle = paper_circle_path()
    # the point (0, 50) is nearest to the circle point at angle pi/2, s = 50 pi
    assert closest_parameter(circle, (0.0, 50.0, 0.0)) == pytest.approx(50 * math.pi, abs=1e-3)
    line = paper_straight_path()
    # (-30, 30) projects onto the 45° line at the origin: s = 0
    assert closest_parameter(line, (-30.0, 30.0), s_range=(-100, 100)) == pytest.approx(0, abs=1e-3)
