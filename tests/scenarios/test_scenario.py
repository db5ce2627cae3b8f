"""Scenario files: shipped scenarios load with the paper's settings; bad input is named.

Paper §5.1: 600 s, three yaw angles one per 200 s, u = 2 m/s, fin limit 45°, W_su = 1, 2, 5,
10; PSD 10 (w1) and 1e-5 (w2); C_s1 = C_s2 = 1, C_s3 = 0.1 (Table 2); robustness cases I
and II (docs/design.md §6).
"""

import math

import numpy as np
import pytest

from auvsim.errors import ConfigError
from auvsim.physics.noise import MomentMatched
from auvsim.scenarios.scenario import list_scenarios, load_scenario, parse_scenario

SHIPPED = [
    "robust_case1",
    "robust_case2",
    "steering",
    "steering_wsu10",
    "steering_wsu2",
    "steering_wsu5",
]


def test_shipped_list():
    # one list of every shipped scenario; a path-following one is told by its [path] table
    steering = [n for n in list_scenarios() if not load_scenario(n).follows_path]
    assert steering == SHIPPED
    assert all(load_scenario(n).reference is not None for n in steering)


def test_kind_comes_from_the_path_table_not_the_name(tmp_path):
    path = tmp_path / "path_but_steering.toml"
    path.write_text("[run]\nduration_s = 10\n")
    scenario = load_scenario(path)
    assert not scenario.follows_path and scenario.reference is not None
    path = tmp_path / "no_prefix.toml"
    path.write_text('[path]\nkind = "straight"\nangle_deg = 0\nstart_ned_m = [0, 0]\n')
    scenario = load_scenario(path)
    assert scenario.follows_path and scenario.reference is None
    # a path scenario has no random input unless it asks for one
    assert scenario.disturbance.process.kind == scenario.disturbance.measurement.kind == "none"


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_scenario_loads_with_the_paper_settings(name):
    s = load_scenario(name)
    assert s.name == name and s.description
    assert s.run.duration_s == 600.0
    assert s.run.speed_m_s == 2.0
    assert s.run.control_substeps * s.run.timestep_s == pytest.approx(s.run.control_period_s)
    assert s.controller.kind == "nhsf" and s.controller.gamma == 1.0
    assert s.controller.fin_limit_rad == pytest.approx(math.radians(45.0))
    assert len(s.reference.yaw_deg) == 3 and s.reference.switch_period_s == 200.0
    d = s.disturbance
    assert (d.c_s1, d.c_s2, d.c_s3) == (1.0, 1.0, 0.1)


@pytest.mark.parametrize(
    ("name", "wsu"),
    [("steering", 1.0), ("steering_wsu2", 2.0), ("steering_wsu5", 5.0), ("steering_wsu10", 10.0)],
)
def test_steering_weights_and_band_limited_noise(name, wsu):
    s = load_scenario(name)
    assert s.controller.wsu == wsu
    assert (s.disturbance.process.kind, s.disturbance.process.psd) == ("band_limited", 10.0)
    assert (s.disturbance.measurement.kind, s.disturbance.measurement.psd) == ("band_limited", 1e-5)
    w1, w2 = s.disturbance.make_noises(s.run.seed)
    x1 = w1.samples(200_000)
    assert x1.var() == pytest.approx(10.0 / s.disturbance.sample_time_s, rel=0.02)


def test_robust_cases():
    c1 = load_scenario("robust_case1").disturbance
    for spec in (c1.process, c1.measurement):
        assert (spec.kind, spec.mean, spec.variance) == ("gaussian", 0.1, 0.2)
    c2 = load_scenario("robust_case2").disturbance
    assert (c2.process.kind, c2.process.mean, c2.process.variance) == ("gaussian", 0.1, 0.2)
    m = c2.measurement
    assert (m.kind, m.mean, m.variance, m.skewness, m.kurtosis) == (
        "non_gaussian",
        0.1,
        0.2,
        0.5,
        5.0,
    )
    dist = m.distribution(c2.sample_time_s)
    assert isinstance(dist, MomentMatched) and dist.family == "SU"


def test_reference_profile():
    ref = load_scenario("steering").reference
    psi_d = ref.desired_yaw_rad(np.array([0.0, 199.9, 200.0, 399.9, 400.0, 600.0]))
    expected = np.radians([ref.yaw_deg[i] for i in (0, 0, 1, 1, 2, 2)])
    np.testing.assert_allclose(psi_d, expected)
    assert ref.desired_yaw_rad(250.0) == pytest.approx(math.radians(ref.yaw_deg[1]))


def test_same_seed_same_noise_other_seed_other_noise():
    d = load_scenario("robust_case2").disturbance
    a1, a2 = d.make_noises(7)
    b1, b2 = d.make_noises(7)
    c1, c2 = d.make_noises(8)
    t = np.arange(0, 600, 0.01)
    assert a1.sample(t).tobytes() == b1.sample(t).tobytes()
    assert a2.sample(t).tobytes() == b2.sample(t).tobytes()
    assert not np.array_equal(a2.sample(t), c2.sample(t))
    assert not np.array_equal(a1.sample(t), a2.sample(t))  # independent channels


def test_load_by_path_uses_file_stem_and_defaults(tmp_path):
    path = tmp_path / "my_run.toml"
    path.write_text('[controller]\nwsu = 3.0\n[disturbance.measurement]\nkind = "none"\n')
    s = load_scenario(path)
    assert s.name == "my_run" and s.source == str(path)
    assert s.controller.wsu == 3.0
    assert s.run.duration_s == 600.0  # default
    assert s.disturbance.make_noises(0)[1] is None
    assert load_scenario(str(path)).controller.wsu == 3.0


# --- errors ---------------------------------------------------------------------------------


def test_unknown_scenario_name_suggests_nearest():
    with pytest.raises(ConfigError, match=r"unknown scenario 'steerng'; did you mean 'steering'\?"):
        load_scenario("steerng")
    with pytest.raises(ConfigError, match=r"'robust_case2'"):
        load_scenario("robust_cas2")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "[run]\nduraton_s = 10.0\n",
            r"unknown key 'duraton_s' in \[run\]; did you mean 'duration_s'\?",
        ),
        (
            "[controler]\nwsu = 2.0\n",
            r"unknown section or key 'controler'; did you mean 'controller'\?",
        ),
        (
            "[controller]\nwsu_ = 2.0\n",
            r"unknown key 'wsu_' in \[controller\]; did you mean 'wsu'\?",
        ),
        (
            "[disturbance.process]\nkind = 'band_limited'\npds = 10.0\n",
            r"unknown key 'pds' in \[disturbance.process\]; did you mean 'psd'\?",
        ),
        (
            "[disturbance]\nmeasurment = {kind = 'none'}\n",
            r"unknown key 'measurment' in \[disturbance\]; did you mean 'measurement'\?",
        ),
        (
            "[controller]\nkind = 'nhfs'\n",
            r"\[controller\] kind: unknown value 'nhfs'; did you mean 'nhsf'\?",
        ),
        (
            "[disturbance.process]\nkind = 'gausian'\n",
            r"unknown value 'gausian'; did you mean 'gaussian'\?",
        ),
    ],
)
def test_unknown_names_suggest_nearest(text, message):
    with pytest.raises(ConfigError, match=message):
        parse_scenario(text, source="bad.toml")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[run]\ntimestep_s = 0.0\n", r"\[run\] timestep_s = 0.0: expected > 0 s"),
        ("[run]\ntimestep_s = -0.01\n", r"\[run\] timestep_s = -0.01: expected > 0 s"),
        ("[run]\nduration_s = 0\n", r"duration_s = 0.0: expected > 0 s"),
        (
            "[run]\ntimestep_s = 0.01\ncontrol_period_s = 0.025\n",
            r"\[run\] control_period_s = 0.025 is not an integer multiple of the physics "
            r"timestep_s = 0.01",
        ),
        (
            "[run]\ntimestep_s = 0.01\ncontrol_period_s = 0.005\n",
            r"\[run\] control_period_s = 0.005 is not an integer multiple",
        ),
        ("[run]\nseed = -1\n", r"seed = -1: expected an integer >= 0"),
        ("[run]\nseed = 1.5\n", r"seed = 1.5: expected an integer >= 0"),
        ("[controller]\nfin_limit_deg = 120\n", r"fin_limit_deg = 120.0: expected 0 < . <= 90 deg"),
        ("[controller]\nwsu = 0\n", r"wsu = 0.0: expected > 0"),
        ("[controller]\norder = 0\n", r"order = 0: expected an integer >= 1"),
        ("[reference]\nyaw_deg = []\n", r"yaw_deg = \[\]: expected a non-empty list"),
        ("[disturbance]\nsample_time_s = 0\n", r"sample_time_s = 0.0: expected > 0 s"),
        (
            "[disturbance.process]\nkind = 'band_limited'\npsd = -10.0\n",
            r"\[disturbance.process\] psd = -10.0: expected >= 0 \(a power spectral density\)",
        ),
        (
            "[disturbance.measurement]\nkind = 'non_gaussian'\nmean = 0.1\nvariance = 0.2\n"
            "skewness = 0.5\nkurtosis = 1.2\n",
            r"\[disturbance.measurement\] kurtosis = 1.2: "
            r"expected kurtosis > skewness² \+ 1 = 1.25",
        ),
        (
            "[disturbance.measurement]\nkind = 'gaussian'\nmean = 0.1\nvariance = -0.2\n",
            r"variance = -0.2: expected > 0",
        ),
        (
            "[disturbance.measurement]\nkind = 'gaussian'\nmean = 0.1\n",
            r"\[disturbance.measurement\] variance: required for kind 'gaussian'",
        ),
        (
            "[disturbance.process]\nkind = 'gaussian'\nvariance = 0.2\npsd = 3.0\n",
            r"\[disturbance.process\] psd: "
            r"not used by kind .gaussian. \(its keys: mean, variance\)",
        ),
        ("[run]\nspeed_m_s = 'fast'\n", r"speed_m_s = 'fast': expected a number"),
    ],
)
def test_out_of_range_values_state_the_allowed_range(text, message):
    with pytest.raises(ConfigError, match=message) as err:
        parse_scenario(text, source="bad.toml")
    assert str(err.value).startswith("bad.toml: ")


def test_malformed_toml_names_file_and_line(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[run]\nduration_s = 600.0\nspeed_m_s 2.0\n")
    with pytest.raises(ConfigError, match=r"broken.toml: malformed TOML: .*line 3") as err:
        load_scenario(path)
    assert str(path) in str(err.value)


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="scenario file not found"):
        load_scenario(tmp_path / "nope.toml")
