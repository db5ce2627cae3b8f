"""HIL / SITL scenario files (auvsim.scenarios.bridged): the shipped ones parse into the
command's arguments, the command line wins over the file, bad files name what is wrong."""

import math

import pytest

from auvsim.cli.hil import noise_from_args, start_from_args
from auvsim.cli.main import build_parser
from auvsim.errors import ConfigError
from auvsim.scenarios.bridged import (
    apply_scenario,
    load_bridged_scenario,
    parse_bridged_scenario,
    shipped_names,
)


def parsed(argv):
    return build_parser().parse_args(argv)


def test_shipped_px4_scenario_sets_the_hil_arguments_and_flags_win():
    assert shipped_names() == ["ardusub_infante", "px4_infante"]
    scenario = load_bridged_scenario("px4_infante")
    assert scenario.kind == "px4"
    args = parsed(["hil", "--duration", "30"])
    apply_scenario(args, scenario, args.defaults, "hil")
    assert args.autopilot == "tcpin:127.0.0.1:4560" and args.max_speed_factor == 4.0
    assert args.duration == 30.0  # given on the command line: the flag wins over 120 s
    assert args.channels == [2, 1, 3] and args.signs == [-1.0, 1.0, 1.0]
    assert args.gps == "surface" and args.gps_rate == 10.0 and args.rate == 250.0
    start = start_from_args(args)
    assert start.at_rest and start.position_ned_m == (0.0, 0.0, 0.0) and start.yaw_rad == 0.0
    assert noise_from_args(args).gyro_bias_sigma == 0.001


def test_shipped_ardusub_scenario_sets_the_mixer():
    scenario = load_bridged_scenario("ardusub_infante")
    args = parsed(["sitl"])
    apply_scenario(args, scenario, args.defaults, "sitl")
    assert args.frame == "simplerov3" and args.pwm_range == [1100.0, 1500.0, 1900.0]
    assert args.scales == [1.0, 1.0, 1.0] and args.port == 9002 and args.depth == 2.0
    with pytest.raises(ConfigError, match="is for ardusub: run it with `auvsim sitl"):
        apply_scenario(parsed(["hil"]), scenario, parsed(["hil"]).defaults, "hil")


def test_a_user_file_needs_only_its_keys(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text('[autopilot]\nkind = "px4"\n[start]\ndepth_m = 5.0\nyaw_deg = 90\n')
    args = parsed(["hil"])
    apply_scenario(args, load_bridged_scenario(path), args.defaults, "hil")
    start = start_from_args(args)
    assert start.position_ned_m[2] == 5.0 and start.yaw_rad == pytest.approx(math.pi / 2)
    assert args.autopilot == "tcpin:127.0.0.1:4560"  # the default, untouched


@pytest.mark.parametrize(
    "text, message",
    [
        ('[autopilot]\nkind = "ardupilot"\n', r"\[autopilot\] kind = 'ardupilot': expected one"),
        ('[autopilot]\nkind = "px4"\n[start]\ndepth = 3\n', r"unknown key 'depth' in \[start\]"),
        ('[autopilot]\nkind = "px4"\n[sensors]\ngyro_noise = 1\n', "unknown key 'gyro_noise'"),
        ('[autopilot]\nkind = "px4"\n[channels]\nframe = "x"\n', "unknown key 'frame'"),
        ('[autopilot]\nkind = "ardusub"\n[channels]\nframe = "x"\n', "frame = 'x': expected"),
        ('[autopilot]\nkind = "px4"\n[start]\nat_rest = 1\n', "expected true or false"),
        ('[autopilot]\nkind = "px4"\nduration_s = -1\n', r"\[autopilot\] duration_s"),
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
