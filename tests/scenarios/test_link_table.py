"""The ``[link]`` table of a scenario (issue 30, item 2): the same impairment as the
``--link-impair`` spec, key for key, for the ground-station link of a steering or path
scenario and the autopilot link of a bridged one; applied by the compositions, replaced by
the command line's; every error names the file, the table and the key."""

from __future__ import annotations

import dataclasses

import pytest

from auvsim.errors import ConfigError
from auvsim.runs import compose
from auvsim.scenarios.bridged import merged, parse_bridged_scenario
from auvsim.scenarios.scenario import parse_scenario
from telemetry.mavlink.impairment import Impairment, parse_impairment
from tests.runs.test_compose import _compose_bridged

# (table text, the spec it equals)
SAME = [
    ("loss = 0.05\njitter_ms = 50", "loss=0.05,jitter_ms=50"),
    ("loss = 0.05\nseed = 7\n[link.gcs.out]\nlatency_ms = 200\n[link.gcs.in]\nreorder = 0.1",
     "loss=0.05,seed=7,out.latency_ms=200,in.reorder=0.1"),
    ("duplicate = 0.2\nlatency_ms = 10\n[link.gcs.in]\nduplicate = 0.0",
     "duplicate=0.2,latency_ms=10,in.duplicate=0"),
    ("[link.gcs.out]\nloss = 0.3\njitter_ms = 1.5", "out.loss=0.3,out.jitter_ms=1.5"),
]  # fmt: skip


@pytest.mark.parametrize(("table", "spec"), SAME)
def test_the_table_is_the_spec(table, spec):
    link = parse_scenario(f"[link.gcs]\n{table}\n", "t").link["gcs"]
    assert link == parse_impairment(spec)
    assert parse_scenario("", "t").link == {}


def test_unequal_directions_stay_apart():
    link = parse_scenario("[link.gcs.out]\nloss = 0.1\n[link.gcs.in]\nlatency_ms = 30\n").link
    assert link["gcs"].outgoing == Impairment(loss=0.1)
    assert link["gcs"].incoming == Impairment(latency_s=0.03)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[link.gsc]\nloss = 0.1", r"<string>: \[link\] unknown link 'gsc'; did you mean 'gcs'"),
        ("[link.autopilot]\nloss = 0.1", r"unknown link 'autopilot'"),
        ("[link.gcs]\nlost = 0.1", r"\[link.gcs\]: unknown key 'lost'"),
        ("[link.gcs]\nloss = 1.0", r"\[link.gcs\]: loss = 1.0: expected a probability in 0..1 "),
        ("[link.gcs]\nloss = -0.1", r"loss = -0.1: expected a probability"),
        ("[link.gcs]\nloss = true", r"loss = True: not a number"),
        ('[link.gcs]\nloss = "0.1"', r"loss = '0.1': not a number"),
        ("[link.gcs]\nlatency_ms = -5", r"latency_ms = -5.0: expected a delay >= 0 ms"),
        ("[link.gcs]\nseed = -1", r"seed = -1: an integer >= 0"),
        ("[link.gcs]\nseed = 1.5", r"seed = 1.5: an integer >= 0"),
        ("[link.gcs]\nout = 0.1", r"\[link.gcs\]: out = 0.1: expected a table"),
        ("[link.gcs.out]\nseed = 1", r"unknown key 'out.seed'"),
        ("[link.gcs.up]\nloss = 0.1", r"unknown key 'up'"),
        ("link = 3", r"\[link\]: expected a table of links"),
        ("[link]\ngcs = 0.1", r"\[link.gcs\]: expected a table"),
    ],
)
def test_errors_name_the_table_and_key(text, message):
    with pytest.raises(ConfigError, match=message):
        parse_scenario(text)


def test_the_vehicle_takes_the_table_and_the_command_line_replaces_it():
    scenario = parse_scenario("[link.gcs]\nloss = 0.05\n[link.gcs.out]\nlatency_ms = 20\n")
    run = compose.compose_vehicle(scenario, gcs_url="udpin:127.0.0.1:0", duration_s=1.0)
    try:
        transport = run.source.endpoint.transport
        assert transport._out.impairment == Impairment(latency_s=0.02, loss=0.05)
        assert transport._in.impairment == Impairment(loss=0.05)
    finally:
        for close in run.closers:
            close()
    given = parse_impairment("in.jitter_ms=5")
    run = compose.compose_vehicle(scenario, gcs_url="udpin:127.0.0.1:0", duration_s=1.0,
                                  endpoint_options={"impairment": given})  # fmt: skip
    try:
        transport = run.source.endpoint.transport
        assert transport._out is None and transport._in.impairment == Impairment(jitter_s=0.005)
    finally:
        for close in run.closers:
            close()


ARDUSUB = '[autopilot]\nkind = "ardusub"\n'
PX4 = '[autopilot]\nkind = "px4"\n'


def test_a_bridged_scenario_has_the_autopilot_link_merged_as_a_whole():
    file = parse_bridged_scenario(ARDUSUB + "[link.autopilot]\nloss = 0.05\nseed = 4\n")
    assert file.link == {"autopilot": parse_impairment("loss=0.05,seed=4")}
    flags = dataclasses.replace(file, link={"autopilot": parse_impairment("in.loss=0.2")})
    assert merged(file, flags).link == flags.link
    assert merged(file, dataclasses.replace(file, link=None)).link == file.link
    with pytest.raises(ConfigError, match=r"\[link\] unknown link 'gcs'; did you mean"):
        parse_bridged_scenario(ARDUSUB + "[link.gcs]\nloss = 0.05\n")
    with pytest.raises(ConfigError, match=r"\[link.autopilot\]: reorder = 2.0"):
        parse_bridged_scenario(PX4 + "[link.autopilot]\nreorder = 2.0\n")


def test_sitl_and_hil_take_the_autopilot_table():
    run, _, _ = _compose_bridged(ARDUSUB + "[link.autopilot]\nloss = 0.05\njitter_ms = 50\n")
    try:
        endpoint = run.source.endpoint
        assert endpoint._out.impairment == endpoint._in.impairment
        assert endpoint._in.impairment == Impairment(jitter_s=0.05, loss=0.05)
    finally:
        for close in run.closers:
            close()
    # PX4's TCP link: what auvsim sends may be lost, what it reads only delayed
    run, _, _ = _compose_bridged(PX4 + "[link.autopilot.out]\nloss = 0.05\n"
                                 "[link.autopilot.in]\nlatency_ms = 30\n")  # fmt: skip
    try:
        transport = run.source.bridge.link.transport
        assert transport._out.impairment == Impairment(loss=0.05)
        assert transport._in.impairment == Impairment(latency_s=0.03)
    finally:
        for close in run.closers:
            close()
