"""Closed-loop path following in MuJoCo (paper §5.2; docs/design.md §5): convergence on the
paper's three paths with the linear stand-ins and with AFPID, a user path from TOML, bad
input, divergence, Table 4 and the figures.

Convergence = the first time after which sqrt(x_b/r² + y_b/r² + (z - z_D)²) < 0.5 m holds
to the end of the run (auvsim.experiments.paths.convergence_time_s). Times quoted in the
comments were measured with these exact runs (u = 2 m/s, Xi = 10 m, 0.1 s control step).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

from auvsim.errors import ConfigError, SimulationDiverged
from auvsim.experiments.paths import (
    convergence_time_s,
    path_metrics,
    plot_all,
    run_all,
    table4_rows,
)
from auvsim.experiments.report import Claim
from auvsim.physics.linearize import linearize
from auvsim.physics.simulator import Simulator
from auvsim.physics.trim import trim_thrust_n
from auvsim.runs.compose import run_scenario
from auvsim.runs.controller_factory import DIVING_STANDIN_GAIN, is_3d, scenario_controllers
from auvsim.runs.loop import PATH_FOLLOWING_CHANNELS
from auvsim.scenarios.scenario import list_scenarios, load_scenario, parse_scenario
from auvsim.scenarios.tomlconfig import shipped_dir
from controllers.afpid import INFANTE_YAW_DEFAULTS, AFPIDYaw
from controllers.base import LinearStateFeedback
from telemetry.record import RunRecord

#: Paper eq. (29a), delta_r = -1.35 v + 1.95 r + 1.0 (psi - psi_d), as u = -K x.
PAPER_29A_GAIN = (1.35, -1.95, -1.0)
PATH_SCENARIOS = ["ocean_transect", "path_circle", "path_helix", "path_spline", "path_straight"]


def _short(name: str, duration_s: float):
    sc = load_scenario(name)
    return dataclasses.replace(sc, run=dataclasses.replace(sc.run, duration_s=duration_s))


def _linear(sc):
    """The paper's eq. (29a) and, for a 3-D path, the LQR diving stand-in."""
    limit = math.radians(45.0)
    depth = LinearStateFeedback(DIVING_STANDIN_GAIN, limit) if is_3d(sc.path) else None
    return LinearStateFeedback(PAPER_29A_GAIN, limit), depth


def _with_kind(sc, kind):
    return dataclasses.replace(sc, controller=dataclasses.replace(sc.controller, kind=kind))


def _error(rec):
    return np.sqrt(rec["x_error_m"] ** 2 + rec["y_error_m"] ** 2 + rec["z_error_m"] ** 2)


#: The shipped path scenarios of the module-scoped runs and how long each is flown [s].
PATH_RUN_S = {"path_straight": 150.0, "path_spline": 250.0, "path_circle": 200.0}


@pytest.fixture(scope="module")
def linear_runs():
    """The paper's structure: eq. (29a) on x = [v, r, psi - psi_d], no turn feedforward."""
    runs = {}
    for name, duration in PATH_RUN_S.items():
        sc = _without_feedforward(_short(name, duration))
        runs[name] = run_scenario(sc, controllers=_linear(sc))
    return runs


def _without_feedforward(sc):
    return dataclasses.replace(
        sc, guidance=dataclasses.replace(sc.guidance, turn_feedforward=False)
    )


@pytest.mark.parametrize(("name", "limit_s"), [("path_spline", 60.0), ("path_circle", 100.0)])
def test_turn_feedforward_removes_the_curved_path_offset(name, limit_s):
    # Same law, regulating about the steady turn (controllers.guidance.TurnFeedforward):
    # the standing offset of the test below goes, the 0.5 m criterion is met and kept.
    sc = _short(name, PATH_RUN_S[name])
    rec = run_scenario(sc, controllers=_linear(sc))
    assert rec.metadata["turn_feedforward"] is True
    t_conv = convergence_time_s(rec["t_s"], _error(rec))
    assert t_conv is not None and t_conv <= limit_s  # measured 53.0 s (spline), 88.8 s (circle)
    assert _error(rec)[rec["t_s"] > limit_s + 20].max() < 0.1


@pytest.fixture(scope="module")
def afpid_runs():
    runs = {}
    for name, duration in PATH_RUN_S.items():
        sc = _short(name, duration)
        runs[name] = run_scenario(
            sc, controllers=scenario_controllers(_with_kind(sc, "afpid"), None)
        )
    return runs


# ----------------------------------------------------------------------- channels, gains
def test_record_channels_are_the_ones_the_rerun_sink_draws():
    from telemetry.rerun import sink as rerun_sink

    names = set(PATH_FOLLOWING_CHANNELS)
    assert set(rerun_sink.TARGET) <= names and set(rerun_sink.PATH) <= names
    assert set(rerun_sink.POSITION) <= names
    # path-frame errors carry "error" -> plotted under plots/path_error_m
    for c in ("x_error_m", "y_error_m", "z_error_m"):
        assert rerun_sink.channel_entity(c).startswith("plots/path_error_m/")


def test_diving_standin_gain_is_the_lqr_of_the_linearised_model():
    # Independent solve: linearise the MuJoCo model at u = 2 m/s, 30 m, and redo the LQR.
    sim = Simulator()
    sim.reset(
        position_ned_m=(0, 0, 30), nu=(2, 0, 0, 0, 0, 0), thrust_n=trim_thrust_n(sim.params, 2)
    )
    lin = linearize(sim)
    states = ["w", "q", "pitch", "down"]
    a = lin.block(states)
    b = lin.block(states, ["stern_plane"])
    q = np.diag([0.0, 0.0, 1 / 0.3**2, 1 / 2.0**2])
    r = np.array([[1 / math.radians(20) ** 2]])
    k = np.linalg.solve(r, b.T @ solve_continuous_are(a, b, q, r)).ravel()
    np.testing.assert_allclose(k, DIVING_STANDIN_GAIN, atol=2e-3)
    assert np.all(np.linalg.eigvals(a - b @ k[None, :]).real < 0)


# ----------------------------------------------------------------------- linear stand-ins
def test_straight_path_linear_standin_converges_by_70_s_and_stays(linear_runs):
    rec = linear_runs["path_straight"]
    assert rec.metadata["outcome"] == "completed"
    assert _error(rec)[0] == pytest.approx(42.43, abs=0.01)  # (-30, 30) vs the 45° line
    t_conv = convergence_time_s(rec["t_s"], _error(rec))
    assert t_conv is not None and t_conv <= 70.0  # measured 65.0 s
    assert _error(rec)[rec["t_s"] > 100].max() < 0.06  # measured 0.047 m, decaying


def test_curved_paths_linear_standin_keeps_a_one_metre_offset(linear_runs):
    # Eq. (29a) has no integral action: in a steady turn it needs a heading error to hold
    # the rudder (measured 5.65° on the circle), and the guidance turns that into a
    # cross-track offset Xi tan(5.65°) = 0.99 m. So the 0.5 m criterion is NOT met on the
    # spline and the circle with this stand-in; the offset stays bounded at ~1 m.
    spline, circle = linear_runs["path_spline"], linear_runs["path_circle"]
    assert spline.metadata["stopped"] == "path end"  # target past s = 400 at ~221 s
    assert convergence_time_s(spline["t_s"], _error(spline)) is None
    assert convergence_time_s(circle["t_s"], _error(circle)) is None
    assert _error(spline)[spline["t_s"] > 60].max() < 1.1  # measured 0.98 m
    late = circle["t_s"] > 150
    assert np.all(_error(circle)[late] < 1.05)  # measured 0.986 m
    heading_error = np.mean(circle["yaw_rad"][late] - circle["yaw_desired_rad"][late])
    assert np.mean(circle["y_error_m"][late]) == pytest.approx(
        10 * math.tan(heading_error), rel=0.02
    )
    # a 1.05 m band is reached and kept
    assert convergence_time_s(circle["t_s"], _error(circle), 1.05) <= 125.0  # measured 118.7 s


def test_circle_is_3d_and_depth_is_held(linear_runs):
    rec = linear_runs["path_circle"]
    assert rec.metadata["depth_control"] is True
    # no heave/pitch excitation from the level turn in this model: depth stays at 30 m
    assert np.abs(rec["z_error_m"]).max() < 1e-6
    np.testing.assert_allclose(rec["target_down_m"], 30.0)


# ----------------------------------------------------------------------- AFPID
@pytest.mark.parametrize(
    ("name", "limit_s"),
    [("path_straight", 50.0), ("path_spline", 40.0), ("path_circle", 80.0)],
)
def test_afpid_converges_on_every_paper_path(afpid_runs, name, limit_s):
    # measured: straight 42.9 s, spline 33.1 s, circle 71.7 s (integral action removes the
    # turn offset that the linear stand-in keeps)
    rec = afpid_runs[name]
    t_conv = convergence_time_s(rec["t_s"], _error(rec))
    assert t_conv is not None and t_conv <= limit_s


def test_afpid_with_rate_derivative_limit_cycles_on_the_straight_path():
    # Why the path runs use derivative="difference": ec = -r ignores d(psi_d)/dt, and the
    # loop through the guidance heading settles into a ~22 s limit cycle of ~1.3 m.
    sc = _short("path_straight", 150.0)
    rate = AFPIDYaw(INFANTE_YAW_DEFAULTS, derivative="rate")
    rec = run_scenario(sc, controllers=(rate, None))
    tail = _error(rec)[rec["t_s"] > 100]
    assert 1.0 < tail.max() < 1.6
    assert convergence_time_s(rec["t_s"], _error(rec)) is None


# ----------------------------------------------------------------------- user path, CLI API
def test_user_helix_toml_runs_end_to_end(tmp_path):
    text = (shipped_dir() / "path_helix.toml").read_text(encoding="utf-8")
    text = text.replace("duration_s = 300.0", "duration_s = 120.0")
    path = tmp_path / "my_helix.toml"
    path.write_text(text, encoding="utf-8")
    assert load_scenario(path).follows_path
    record_path = tmp_path / "helix.npz"
    rec = run_scenario(str(path), seed=7, record_path=record_path)
    assert rec.metadata["outcome"] == "completed" and rec.metadata["seed"] == 7
    assert rec.metadata["scenario"] == "my_helix" and rec.metadata["controller"] == "afpid"
    assert rec.metadata["depth_control"] is True
    loaded = RunRecord.load(record_path)
    np.testing.assert_array_equal(loaded["z_error_m"], rec["z_error_m"])
    # the depth loop works: starts 3 m above the path and tracks the 2 % descent
    assert rec["z_error_m"][0] == pytest.approx(-3.0)
    assert np.abs(rec["stern_rad"]).max() > math.radians(1.0)
    t_conv = convergence_time_s(rec["t_s"], _error(rec))
    assert t_conv is not None and t_conv <= 70.0  # measured 65.2 s
    assert rec["target_down_m"][-1] == pytest.approx(5 + 0.02 * rec["s_r"][-1])


def test_shipped_path_scenarios_and_kinds():
    # a scenario follows a path because it has a [path] table (the names only say so)
    assert [n for n in list_scenarios() if load_scenario(n).follows_path] == PATH_SCENARIOS
    for name in PATH_SCENARIOS:
        sc = load_scenario(name)
        assert sc.guidance.lookahead_m == 10.0 and sc.run.speed_m_s == 2.0
    circle = load_scenario("path_circle")
    assert circle.start.position_ned_m == (0.0, 0.0, 30.0) and circle.s0 == 0.0
    assert load_scenario("path_straight").start.position_ned_m[:2] == (-30.0, 30.0)
    assert load_scenario("path_spline").start.position_ned_m[:2] == (20.0, -10.0)


def test_nhsf_kind_builds_the_synthesised_steering_and_diving_laws():
    from controllers.nhsf import NHSFController

    steering, depth = scenario_controllers(load_scenario("path_circle"), Simulator().params)
    assert isinstance(steering, NHSFController) and isinstance(depth, NHSFController)
    assert steering.synthesis.order == 2 and depth.synthesis.model.n == 4


# ----------------------------------------------------------------------- bad input
BASE = """
[path]
kind = "expression"
x = "s"
y = "0"
s_range = [0.0, 100.0]
"""


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (BASE.replace('x = "s"', 'x = "cos(s"'), r"path\.x: cannot parse"),
        (BASE.replace('x = "s"', 'x = "foo(s)"'), r"path\.x: unknown function"),
        (BASE.replace('x = "s"', 'x = "1"'), r"path.*(degenerate|zero tangent|tangent)"),
        (
            '[path]\nkind = "spline"\nx = [0.0, 1.0]\ny = [0.0]\ns_range = [-1.0, 1.0]\n'.replace(
                "x = [0.0, 1.0]", "x = [0.0, 0.0, 1.0]"
            ),
            r"path.*tangent",
        ),  # x = s² stops at s = 0
        (BASE + "[guidance]\nlookahead_m = 0.0\n", r"\[guidance\] lookahead_m = 0.0: expected > 0"),
        (BASE + "[guidance]\nlookahead_m = -5\n", r"\[guidance\] lookahead_m = -5.0: expected > 0"),
        (BASE + "[guidance]\nlookahed_m = 10\n", r"unknown key 'lookahed_m'.*'lookahead_m'"),
        (BASE.replace("s_range", "s_rang"), r"unknown key 's_rang' in \[path\].*'s_range'"),
        ('[path]\nkind = "circle"\nradius = 100\n', r"unknown key 'radius'.*'radius_m'"),
        ('[path]\nkind = "circel"\n', r"\[path\] kind: unknown value 'circel'.*'circle'"),
        (BASE + "[strat]\nyaw_deg = 0\n", r"unknown section or key 'strat'.*'start'"),
        (BASE + "[start]\nposition_ned_m = [1, 2]\n", r"\[start\] position_ned_m"),
        (BASE + '[controller]\nkind = "pid"\n', r"\[controller\] kind"),
        (BASE + "[reference]\nyaw_deg = [10]\n", r"\[reference\] is only for a steering"),
        ("[guidance]\nlookahead_m = 5\n", r"\[guidance\] is only for a path-following"),
    ],
)
def test_bad_input_names_the_field(text, match):
    with pytest.raises(ConfigError, match=match):
        parse_scenario(text, source="bad.toml")


def test_lookahead_checked_by_the_runner_too():
    sc = _short("path_straight", 1.0)
    bad = dataclasses.replace(sc, guidance=dataclasses.replace(sc.guidance, lookahead_m=0.0))
    with pytest.raises(ConfigError, match="lookahead_m"):
        run_scenario(bad, controllers=_linear(sc))


# ----------------------------------------------------------------------- divergence
def test_record_is_kept_on_divergence(tmp_path):
    class Exploding:
        def __call__(self, t_s, x):
            return 0.1 if t_s < 5.0 else float("nan")

        def reset(self):
            pass

    sc = _short("path_straight", 60.0)
    record_path = tmp_path / "diverged.npz"
    with pytest.raises(SimulationDiverged) as info:
        run_scenario(sc, controllers=(Exploding(), None), record_path=record_path)
    rec = info.value.record
    assert rec.metadata["outcome"].startswith("SimulationDiverged")
    assert 4.9 <= rec["t_s"][-1] <= 5.2
    assert RunRecord.load(record_path).metadata["outcome"] == rec.metadata["outcome"]


# ----------------------------------------------------------------------- table 4, figures
def test_convergence_time():
    t = np.arange(6.0)
    assert convergence_time_s(t, [3, 1, 0.2, 0.6, 0.1, 0.1]) == 4.0
    assert convergence_time_s(t, [0.1] * 6) == 0.0
    assert convergence_time_s(t, [0.1, 0.1, 0.1, 0.1, 0.1, 0.7]) is None
    assert convergence_time_s(t, [np.nan, 0.1, 0.1, 0.1, 0.1, 0.1]) == 1.0


def test_table4_rows_and_figures(tmp_path):
    def factory(sc, params):
        return _linear(sc) if sc.controller.kind == "nhsf" else scenario_controllers(sc, params)

    messages = []
    results = run_all(factory, progress=messages.append, duration_s=20.0)
    assert set(results) == {
        (p, k) for p in ("straight", "spline", "circle") for k in ("nhsf", "afpid")
    }
    assert len(messages) == 12
    rows = table4_rows(results, labels={"nhsf": "linear stand-in"})
    claims = [r for r in rows if isinstance(r, Claim)]
    rows = [r for r in rows if not isinstance(r, Claim)]
    mse = [r for r in rows if r.section.endswith("(MSE)")]
    assert len(mse) == 18  # 3 paths x 2 controllers x (x, y, z)
    m = path_metrics(results[("straight", "nhsf")])
    assert any(r.ours == f"{m['mse_y_m2']:.4g}" and "straight" in r.quantity for r in mse)
    # the verdict table's path claims (§5.2) that 20 s can measure: the three MSE claims
    # (neither controller converges within 20 s, so the two convergence claims have no
    # number and stay detail rows, "not comparable")
    assert [c.claim.split(":")[0] for c in claims] == [
        "Straight path",
        "Spline path",
        "Circle path",
    ]
    assert all("MSE" in c.claim for c in claims)
    assert all(c.verdict in ("holds", "does not hold", "within noise") for c in claims)
    comparison = [r for r in rows if r.section.endswith("comparison")]
    # 5 claims over the whole run, the 3 MSE claims again after convergence
    assert len(comparison) == 8
    assert all(r.ours in ("holds", "does not hold", "within noise", "not comparable")
               for r in comparison)  # fmt: skip
    assert [r.ours for r in comparison if "faster" in r.quantity] == ["not comparable"] * 2
    figures = plot_all(results, tmp_path, labels={"nhsf": "linear stand-in"})
    assert [f.name for f in figures] == ["path_straight.png", "path_spline.png", "path_circle.png"]
    assert all(f.stat().st_size > 10_000 for f in figures)


@pytest.mark.parametrize(
    ("name", "limit_s"),
    [("path_straight", 75.0), ("path_spline", 60.0), ("path_circle", 100.0)],
)
def test_nhsf_converges_on_each_paper_path_and_stays(name, limit_s):
    # The synthesised second-order NHSF laws (steering, and diving on the 3-D circle) with
    # the turn feedforward; measured 67.1 s, 51.8 s, 91.4 s to stay within 0.5 m.
    rec = run_scenario(name)
    assert rec.metadata["controller"] == "nhsf" and rec.metadata["outcome"] == "completed"
    t_conv = convergence_time_s(rec["t_s"], _error(rec))
    assert t_conv is not None and t_conv <= limit_s
    assert _error(rec)[rec["t_s"] > rec["t_s"][-1] - 50].max() < 0.1


def test_nhsf_diving_law_follows_the_descending_helix(tmp_path):
    # The user helix (3 m above the path at the start, descending 1 m per 50 m) with the
    # NHSF steering *and* diving laws: the depth loop is exercised (measured: converged
    # from 41.0 s; |z - z_D| <= 0.127 m after 60 s, a small standing offset of the
    # integral-free law on the 1.1 deg glide).
    text = (
        (shipped_dir() / "path_helix.toml").read_text().replace('kind = "afpid"', 'kind = "nhsf"')
    )
    scenario = tmp_path / "helix_nhsf.toml"
    scenario.write_text(text)
    rec = run_scenario(scenario)
    assert rec.metadata["controller"] == "nhsf" and rec.metadata["depth_control"] is True
    assert convergence_time_s(rec["t_s"], _error(rec)) <= 50.0
    assert np.abs(rec["z_error_m"])[rec["t_s"] > 60].max() < 0.2
    assert np.abs(rec["stern_rad"]).max() > math.radians(10)  # the stern plane did work
