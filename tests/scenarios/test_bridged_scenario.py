"""Autopilot scenario files (auvsim.scenarios.bridged): the shipped ones parse into typed
settings, the command line wins over the file, bad files name what is wrong."""

import math

import pytest

from auvsim.cli import hil, sitl
from auvsim.cli.arguments import bridged_settings
from auvsim.cli.main import build_parser
from auvsim.errors import ConfigError
from auvsim.runs.compose import vehicle_start
from auvsim.scenarios.bridged import (
    AutopilotSettings,
    BridgedScenario,
    SensorSettings,
    StartSettings,
    load_bridged_scenario,
    merged,
    parse_bridged_scenario,
    shipped_names,
)


def settings(command, argv):
    """The resolved settings of ``auvsim COMMAND ARGV`` (defaults <- file <- flags)."""
    module = {"hil": hil, "sitl": sitl}[command]
    args = build_parser().parse_args([command, *argv])
    return bridged_settings(args, module.DEFAULTS, module._flags(args), command)


def test_shipped_px4_scenario_sets_the_hil_settings_and_flags_win():
    assert shipped_names() == ["ardusub_infante", "ardusub_mission", "px4_infante"]
    scenario = load_bridged_scenario("px4_infante")
    assert scenario.kind == "px4" and scenario.autopilot.speed_factor == 4.0
    s = settings("hil", ["px4_infante", "--duration", "30"])
    assert s.name == "px4_infante"
    assert s.autopilot.url == "tcpin:127.0.0.1:4560" and s.autopilot.speed_factor == 4.0
    assert s.autopilot.duration_s == 30.0  # given on the command line: the flag wins over 120 s
    assert s.channels.outputs == (2, 1, 3) and s.channels.signs == (-1.0, 1.0, 1.0)
    assert s.gps.mode == "surface" and s.gps.rate_hz == 10.0 and s.autopilot.rate_hz == 250.0
    start = vehicle_start(s.start)
    assert start.at_rest and start.position_ned_m == (0.0, 0.0, 0.0) and start.yaw_rad == 0.0
    assert s.sensors.noise().gyro_bias_sigma == 0.001


def test_a_flag_equal_to_the_default_still_wins_over_the_file():
    # px4_infante says 120 s and at rest; the command line says 60 s (the command's own
    # default) and cruising: the command line wins although it repeats the default.
    s = settings("hil", ["px4_infante", "--duration", "60", "--no-at-rest"])
    assert s.autopilot.duration_s == 60.0 and s.start.at_rest is False
    s = settings("hil", ["px4_infante", "--speed-factor", "max"])
    assert math.isinf(s.autopilot.speed_factor)


def test_noise_overrides_merge_key_by_key_and_the_flag_wins():
    s = settings(
        "hil", ["px4_infante", "--noise", "gyro_bias_sigma=0", "--noise", "mag_noise_gauss=0.01"]
    )
    noise = s.sensors.noise()
    assert noise.gyro_bias_sigma == 0.0 and noise.mag_noise_gauss == 0.01
    assert s.sensors.preset == "typical" and s.sensors.seed == 0
    assert settings("hil", ["--sensor-seed", "7"]).sensors.seed == 7


def test_shipped_ardusub_scenario_sets_the_mixer():
    s = settings("sitl", ["ardusub_infante"])
    assert s.channels.frame == "simplerov5" and s.channels.pwm_range_us == (1100.0, 1500.0, 1900.0)
    assert s.channels.scales == (1.0, 1.0, 1.0) and s.autopilot.url == "udpin:127.0.0.1:9002"
    assert s.start.depth_m == 2.0
    with pytest.raises(ConfigError, match="is for ardusub: run it with `auvsim sitl"):
        settings("hil", ["ardusub_infante"])


def test_shipped_ardusub_mission_scenario_starts_at_rest_at_the_surface():
    """ArduSub zeroes its barometer at boot: the mission's depths are below the surface
    only if it boots there (docs/ardusub.md, "Missions")."""
    s = settings("sitl", ["ardusub_mission"])
    assert s.start.depth_m == 0.0 and s.start.at_rest and s.channels.frame == "simplerov5"
    assert s.navigation.dvl == "a50" and s.navigation.usbl == "ugps_g2"


def test_a_user_file_needs_only_its_keys(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text('[autopilot]\nkind = "px4"\n[start]\ndepth_m = 5.0\nyaw_deg = 90\n')
    s = settings("hil", [str(path)])
    start = vehicle_start(s.start)
    assert start.position_ned_m[2] == 5.0 and start.yaw_rad == pytest.approx(math.pi / 2)
    assert s.autopilot.url == "tcpin:127.0.0.1:4560"  # the default, untouched


def test_merged_lays_only_the_settings_that_are_set():
    base = BridgedScenario(
        "base", "px4", AutopilotSettings(url="a", duration_s=1.0), StartSettings(depth_m=3.0),
        SensorSettings(preset="off", overrides={"gyro_noise_density": 1.0, "mag_noise_gauss": 2.0}),
    )  # fmt: skip
    top = BridgedScenario(
        "top", "px4", AutopilotSettings(duration_s=5.0),
        sensors=SensorSettings(overrides={"mag_noise_gauss": 9.0}),
    )  # fmt: skip
    m = merged(base, top)
    assert m.autopilot == AutopilotSettings(url="a", duration_s=5.0)
    assert m.start.depth_m == 3.0 and m.sensors.preset == "off"
    assert m.sensors.overrides == {"gyro_noise_density": 1.0, "mag_noise_gauss": 9.0}


@pytest.mark.parametrize(
    "text, message",
    [
        ('[autopilot]\nkind = "ardupilot"\n', r"\[autopilot\] kind = 'ardupilot': expected one"),
        ('[autopilot]\nkind = "px4"\n[start]\ndepth = 3\n', r"unknown key 'depth' in \[start\]"),
        ('[autopilot]\nkind = "px4"\n[sensors]\ngyro_noise = 1\n', "unknown key 'gyro_noise'"),
        ('[autopilot]\nkind = "px4"\n[channels]\nframe = "x"\n', "unknown key 'frame'"),
        ('[autopilot]\nkind = "ardusub"\n[channels]\nframe = "x"\n', r"frame: unknown value 'x'"),
        ('[autopilot]\nkind = "px4"\n[start]\nat_rest = 1\n', "expected true or false"),
        ('[autopilot]\nkind = "px4"\nduration_s = -1\n', r"\[autopilot\] duration_s"),
        ('[autopilot]\nkind = "px4"\nspeed_factor = "fast"\n', r"expected a number > 0 or \"max\""),
        ('[autopilot]\nkind = "px4"\nmax_speed_factor = 4\n', "did you mean 'speed_factor'"),
        ("[vehicle]\n", "unknown key 'vehicle'"),
    ],
)
def test_bad_files_name_table_key_and_expectation(text, message):
    with pytest.raises(ConfigError, match=message) as caught:
        parse_bridged_scenario(text, "bad", "bad.toml")
    assert "bad.toml" in str(caught.value)


def test_unknown_name_suggests_the_shipped_ones():
    with pytest.raises(ConfigError, match="did you mean 'px4_infante'"):
        load_bridged_scenario("px4_infant")


def test_a_scenario_file_that_cannot_be_read_is_named(tmp_path):
    with pytest.raises(ConfigError, match=r"none\.toml: cannot read the scenario file"):
        load_bridged_scenario(tmp_path / "none.toml")


# ============================================================================ navigation
def test_shipped_scenarios_turn_the_navigation_on_over_the_worlds_floor():
    for name in ("px4_infante", "ardusub_infante", "ardusub_mission"):
        s = load_bridged_scenario(name)
        assert s.navigation.dvl == "a50" and s.navigation.usbl == "ugps_g2"
        assert s.ocean.seafloor.depth_m == 30.0  # [ocean.seafloor] of the file


def test_navigation_table_refuses_bad_values():
    base = '[autopilot]\nkind = "px4"\n[navigation]\n'
    with pytest.raises(ConfigError, match=r"\[navigation\] dvl"):
        parse_bridged_scenario(base + 'dvl = "a500"\n')
    with pytest.raises(
        ConfigError,
        match=r"seafloor_depth_m: the seafloor is the world's; set "
        r"\[ocean.seafloor\] depth_m",
    ):
        parse_bridged_scenario(base + "seafloor_depth_m = 30\n")  # the old key, moved
    with pytest.raises(ConfigError, match="url"):
        parse_bridged_scenario(base + 'url = "tcp:127.0.0.1:5762"\n')  # px4: its HIL link
    settings = parse_bridged_scenario(base + 'dvl = "a50"\n').navigation
    with pytest.raises(ConfigError, match=r"locks on the seafloor: set \[ocean.seafloor\]"):
        settings.suite(0, None)
    usbl_only = parse_bridged_scenario(base + 'usbl = "ugps_g2"\n').navigation
    assert usbl_only.suite(0, None).dvl is None  # a USBL needs no floor


def test_cli_refuses_a_dvl_without_a_seafloor_before_opening_any_port(tmp_path, capsys):
    from auvsim.cli import main

    assert main(["hil", "--dvl", "a50", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "[ocean.seafloor] depth_m" in err[0] and "--seafloor-depth" in err[0]
    assert err[0].startswith("auvsim hil: error: [navigation] dvl")
