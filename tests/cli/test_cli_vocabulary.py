"""One command-line vocabulary (issue 16, item 4): every help text prints a default once and
never "(default: None)"; the options of run, hil, sitl and vehicle mean one thing each."""

from __future__ import annotations

import argparse
import importlib.metadata
import math
import re

import pytest

from auvsim.cli.arguments import parse_endpoint, speed_factor
from auvsim.cli.main import build_parser, main


def _commands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def _help_entries(text: str) -> dict[str, str]:
    """Option or positional name -> its whole help entry (joined lines) in ``--help``."""
    entries, name = {}, None
    for line in text.splitlines():
        start = re.match(r"^  (\S+)", line)
        if start:
            name = start.group(1).rstrip(",")
            entries[name] = line.strip()
        elif name and line.startswith("   "):
            entries[name] += " " + line.strip()
        else:
            name = None
    return entries


def test_every_help_entry_says_its_default_at_most_once_and_never_none():
    commands = _commands()
    assert {"run", "hil", "sitl", "vehicle", "bench", "synth", "reproduce"} <= set(commands)
    for name, command in commands.items():
        entries = _help_entries(command.format_help())
        assert entries, f"{name}: no help entries parsed"
        for option, text in entries.items():
            where = f"auvsim {name} {option}: {text!r}"
            assert "(default: None)" not in text, where
            assert text.count("default") <= 1, where


def test_the_help_check_catches_a_duplicated_default():
    # the same check on a parser with the old formatter's double "default"
    parser = argparse.ArgumentParser(formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--depth", type=float, default=0.0, help="depth [m] (default 0)")
    parser.add_argument("--seed", type=int, help="seed")
    entries = _help_entries(parser.format_help())
    assert entries["--depth"].count("default") == 2
    assert "(default: None)" in entries["--seed"]


def test_version_prints_the_installed_version(capsys):
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out.strip() == f"auvsim {importlib.metadata.version('auvsim')}"


def _options(command: argparse.ArgumentParser) -> dict[str, argparse.Action]:
    return {s: a for a in command._actions for s in a.option_strings}


@pytest.mark.parametrize("name", ["run", "hil", "sitl", "vehicle"])
def test_the_four_runs_share_one_vocabulary(name):
    command = _commands()[name]
    options = _options(command)
    positionals = [a.dest for a in command._actions if not a.option_strings]
    assert positionals == ["scenario"], "the scenario is the positional argument"
    assert options["--speed-factor"].type is speed_factor  # one pacing option, one type
    for old in ("--mavlink", "--no-pacing", "--max-speed-factor", "--realtime", "--scenario",
                "--bind", "--port"):  # fmt: skip
        assert old not in options, f"{name} still has {old}"
    endpoint = {"run": "--gcs", "vehicle": "--gcs", "hil": "--autopilot", "sitl": "--autopilot"}
    assert endpoint[name] in options
    # --seed is the scenario's noise seed (run); the instruments' seed has its own name
    assert ("--seed" in options) == (name == "run")
    assert ("--sensor-seed" in options) == (name in ("hil", "sitl"))


@pytest.mark.parametrize("name", ["hil", "sitl"])
def test_choices_are_declared_where_there_are_choices(name):
    options = _options(_commands()[name])
    assert options["--sensor-noise"].choices == ("off", "typical")
    key = {"hil": "--gps", "sitl": "--frame"}[name]
    assert options[key].choices


def test_speed_factor_is_a_positive_number_or_max():
    assert speed_factor("4") == 4.0 and speed_factor("0.5") == 0.5
    assert math.isinf(speed_factor("max"))
    for bad in ("0", "-1", "nan", "inf", "fast"):
        with pytest.raises(argparse.ArgumentTypeError, match="expected a number > 0"):
            speed_factor(bad)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("udpout:127.0.0.1:70000", "port 70000: expected 1..65535"),
        ("tcpin:127.0.0.1:-1", "port -1: expected 1..65535 (or 0: any free port)"),
        ("udpout:127.0.0.1:x", "port 'x': expected an integer 1..65535"),
        ("udpout:127.0.0.1:0", "port 0 (any free port) is only for a listening udpin/tcpin"),
        ("serial:/dev/ttyACM0", "expected udpout:HOST:PORT (a), tcpin:HOST:PORT (b)"),
        ("udpout::14550", "expected udpout:HOST:PORT"),
    ],
)
def test_endpoint_urls_name_what_is_wrong(text, message):
    with pytest.raises(ValueError) as caught:
        parse_endpoint(text, {"udpout": "a", "tcpin": "b"})
    assert message in str(caught.value) and repr(text) in str(caught.value)


def test_endpoint_keeps_host_and_port():
    endpoint = parse_endpoint("udpin:0.0.0.0:9002", {"udpin": "listen"})
    assert (endpoint.scheme, endpoint.host, endpoint.port) == ("udpin", "0.0.0.0", 9002)
    assert str(endpoint) == "udpin:0.0.0.0:9002"


def test_bench_modes_are_mutually_exclusive(capsys):
    with pytest.raises(SystemExit) as refused:
        main(["bench", "--fleet", "--synthesis"])
    assert refused.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err
    assert main(["bench", "--fleet", "--steps", "10"]) == 2
    assert "--steps/--repeats: only for the physics step benchmark" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["bench", "--convergence", "--fleet"])
    capsys.readouterr()
    assert main(["bench", "--convergence", "--steps", "10"]) == 2
    assert "--steps: only for the physics step benchmark, not --convergence" in (
        capsys.readouterr().err
    )
    assert main(["bench", "--px4", "/nowhere"]) == 2
    assert "--px4: only with --lockstep" in capsys.readouterr().err
    assert main(["bench", "--lockstep", "--repeats", "2"]) == 2
    assert "not --lockstep" in capsys.readouterr().err
    assert main(["bench", "--campaign-steps", "study.toml", "--repeats", "2"]) == 2
    assert "not --campaign-steps" in capsys.readouterr().err
    assert main(["bench", "--campaign-steps", "/nowhere/study.toml"]) == 2
    assert "/nowhere/study.toml: campaign spec not found" in capsys.readouterr().err
