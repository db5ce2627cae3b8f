"""The one composition point: every shipped scenario, through every command that takes it,
builds the world the scenario names (ocean, seafloor, disturbance, controller kind, a
plug-in factory), and the core stepped by hand gives the record of ``run()``.

The expectations are read from the scenario files themselves (parsed as TOML here, not by
the project's parser), so a command that drops a table fails here.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from importlib import resources

import numpy as np
import pytest

from auvsim.cli import hil as hil_cli
from auvsim.cli import sitl as sitl_cli
from auvsim.cli.main import main
from auvsim.errors import ConfigError, SimulationDiverged
from auvsim.runs import compose
from auvsim.runs.core import Command
from auvsim.runs.world import World
from auvsim.scenarios.bridged import merged, parse_bridged_scenario, shipped_names
from auvsim.scenarios.scenario import list_scenarios, load_scenario
from controllers.afpid import AFPIDYaw
from controllers.base import LinearStateFeedback
from controllers.nhsf import AugmentedNHSFController, NHSFController

SCENARIOS = resources.files("auvsim.scenarios")
BEYOND = [f"beyond/{p.name[:-5]}" for p in (SCENARIOS / "beyond").iterdir()
          if p.name.endswith(".toml")]  # fmt: skip
ONBOARD = sorted(list_scenarios() + BEYOND)
#: The steering law class of each [controller] kind (the paper's law, its linear part, AFPID).
LAW_CLASS = {"nhsf": NHSFController, "linear": LinearStateFeedback, "afpid": AFPIDYaw}


def _law_class(table: dict):
    """The steering law class the [controller] table asks for (an integral or servo state
    augments the NHSF law, controllers.nhsf.AugmentedNHSFController)."""
    c = table.get("controller", {})
    if c.get("kind", "nhsf") == "nhsf" and (c.get("integral") or c.get("servo_in_model")):
        return AugmentedNHSFController
    return LAW_CLASS[c.get("kind", "nhsf")]


def _toml(name: str) -> dict:
    return tomllib.loads((SCENARIOS / f"{name}.toml").read_text(encoding="utf-8"))


def _scenario(name: str):
    return load_scenario(str(SCENARIOS / f"{name}.toml")) if "/" in name else load_scenario(name)


def _check_world(world: World, sim, table: dict, start_depth_m: float, sitl=False) -> None:
    """The world and simulator carry exactly the [ocean] and [disturbance] of ``table``
    (``sitl``: the SITL backend adds the free surface to whatever ocean there is)."""
    ocean = table.get("ocean")
    assert (world.ocean is None) == (ocean is None)
    assert (sim.ocean is None) == (ocean is None and not sitl)
    if sitl:
        assert sim.ocean.config.free_surface
    if ocean is not None:
        assert (world.ocean.waves is None) == ("waves" not in ocean)
        assert (world.ocean.current is None) == ("current" not in ocean)
        assert world.ocean.free_surface == ocean.get("free_surface", False)
        floor = ocean.get("seafloor")
        if floor is None:
            assert sim.altitude_m() is None
        else:  # the hull at its start: altitude = floor depth - depth
            assert sim.altitude_m() == pytest.approx(floor["depth_m"] - start_depth_m, abs=1e-9)
    disturbance = table.get("disturbance", {})
    process = disturbance.get("process", {}).get("kind", "band_limited" if disturbance else None)
    expected_disturbed = disturbance != {} and process != "none"
    if "path" in table and "disturbance" not in table:
        expected_disturbed = False  # a path scenario without [disturbance] is quiet
    assert world.disturbed == expected_disturbed
    if disturbance:
        assert world.c_s1 == disturbance.get("c_s1", 1.0)
        assert world.c_s2 == disturbance.get("c_s2", 1.0)
        assert world.c_s3 == disturbance.get("c_s3", 0.1)


@pytest.mark.parametrize("name", ONBOARD)
def test_run_composes_the_scenarios_world_and_controller(name):
    table = _toml(name)
    run = compose.compose_run(_scenario(name), duration_s=1.0)
    run.core.reset()
    start_depth = table.get("start", {}).get("position_ned_m", [0, 0, 0])[2]
    _check_world(run.world, run.sim, table, start_depth)
    kind = table.get("controller", {}).get("kind", "nhsf")
    assert type(run.source.steering) is _law_class(table)
    assert run.metadata["controller"] == kind
    assert run.sim.timestep_s == table.get("run", {}).get("timestep_s", 0.01)


@pytest.mark.parametrize("name", ONBOARD)
def test_vehicle_composes_the_scenarios_world_and_controller(name):
    table = _toml(name)
    run = compose.compose_vehicle(_scenario(name), duration_s=1.0)
    start_depth = table.get("start", {}).get("position_ned_m", [0, 0, 0])[2]
    _check_world(run.world, run.sim, table, start_depth)
    kind = table.get("controller", {}).get("kind", "nhsf")
    assert type(run.source.steering) is _law_class(table)
    assert run.metadata["scenario_controller"] == kind
    # [guidance] turn_feedforward, on by default for a path (auvsim/scenarios/scenario.py)
    ff = "path" in table and table.get("guidance", {}).get("turn_feedforward", True)
    assert (run.source.feedforward is not None) == ff


def _settings(command_module, name_or_text: str):
    """Resolved settings of a bridged scenario as the command resolves them (its defaults
    under the file), listening on a free loopback port."""
    if name_or_text in shipped_names():
        text = (SCENARIOS / "autopilot" / f"{name_or_text}.toml").read_text(encoding="utf-8")
        name = name_or_text
    else:
        text, name = name_or_text, "inline"
    file = parse_bridged_scenario(text, name)
    settings = dataclasses.replace(merged(command_module.DEFAULTS, file), name=name)
    port0 = "tcpin:127.0.0.1:0" if file.kind == "px4" else "udpin:127.0.0.1:0"
    autopilot = dataclasses.replace(settings.autopilot, url=port0,
                                    timeout_s=settings.autopilot.timeout_s or 1.0)  # fmt: skip
    return dataclasses.replace(settings, autopilot=autopilot), tomllib.loads(text)


def _compose_bridged(name_or_text):
    text = name_or_text
    if name_or_text in shipped_names():
        text = (SCENARIOS / "autopilot" / f"{name_or_text}.toml").read_text(encoding="utf-8")
    kind = tomllib.loads(text)["autopilot"]["kind"]
    module = hil_cli if kind == "px4" else sitl_cli
    settings, table = _settings(module, name_or_text)
    if kind == "px4":
        run = compose.compose_hil(settings, connect_timeout_s=0.1)
    else:
        settings = dataclasses.replace(
            settings, navigation=dataclasses.replace(settings.navigation, url="tcp:127.0.0.1:1")
        )
        run = compose.compose_sitl(settings)
    return run, table, settings


@pytest.mark.parametrize("name", shipped_names())
def test_autopilot_scenarios_compose_their_world(name):
    run, table, settings = _compose_bridged(name)
    try:
        run.core.reset()
        sitl = table["autopilot"]["kind"] == "ardusub"
        _check_world(run.world, run.sim, table, settings.start.depth_m, sitl)
        assert run.metadata["command"] == ("hil" if table["autopilot"]["kind"] == "px4" else "sitl")
    finally:
        for close in run.closers:
            close()


PAPER_WORLD = """
[disturbance]
c_s1 = 1.0
c_s2 = 2.0
c_s3 = 0.1
[disturbance.process]
kind = "band_limited"
psd = 10.0
[disturbance.measurement]
kind = "gaussian"
variance = 0.5
[ocean]
free_surface = true
[ocean.current]
speed_m_s = 0.3
direction_deg = 90.0
[ocean.seafloor]
depth_m = 25.0
"""


@pytest.mark.parametrize("autopilot", ["px4", "ardusub"])
def test_a_bridged_scenario_carries_the_papers_disturbance_and_an_ocean(autopilot):
    text = f'[autopilot]\nkind = "{autopilot}"\n[start]\ndepth_m = 5.0\n' + PAPER_WORLD
    run, table, _ = _compose_bridged(text)
    try:
        run.core.reset()
        _check_world(run.world, run.sim, table, 5.0, sitl=autopilot == "ardusub")
        assert run.world.disturbed and run.world.measures_noise
        assert (run.world.c_s1, run.world.c_s2) == (1.0, 2.0)  # unequal: each on its own axis
        assert run.sim.water_velocity_list() == pytest.approx([0.0, 0.3, 0.0], abs=1e-12)
    finally:
        for close in run.closers:
            close()


def test_a_plugin_factory_is_what_run_and_vehicle_fly(tmp_path, monkeypatch):
    (tmp_path / "my_law.py").write_text(
        "from controllers.base import LinearStateFeedback\n"
        "def make(params, scenario):\n"
        "    return LinearStateFeedback([0.0, 0.0, 0.5], 0.3)\n",
        encoding="utf-8",
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    text = (SCENARIOS / "steering.toml").read_text(encoding="utf-8")
    text = text.replace('kind = "nhsf"', 'kind = "python"\nfactory = "my_law:make"', 1)
    path = tmp_path / "plugin.toml"
    path.write_text(text, encoding="utf-8")
    for composed in (compose.compose_run(path, duration_s=1.0),
                     compose.compose_vehicle(path, duration_s=1.0)):  # fmt: skip
        law = composed.source.steering
        assert isinstance(law, LinearStateFeedback)
        np.testing.assert_array_equal(law.gain, [0.0, 0.0, 0.5])


def test_the_world_applies_w1_whatever_commands_the_actuators():
    """A source that commands nothing (fins 0, thrust trim) still feels the paper's w1:
    its record's w1 is the scenario's stream, and the hull's sway responds to it."""
    scenario = load_scenario("steering")
    run = compose.compose_run(scenario, duration_s=20.0)
    core = run.core
    state = core.reset(channels=())
    thrust = core.start.thrust_n(core.sim.params)
    while state.time_s < 20.0 - 1e-9:
        state = core.step(Command(0.0, 0.0, thrust))
    record = core.finish(Command(0.0, 0.0, thrust))
    w1_stream, w2_stream = scenario.disturbance.make_noises(scenario.run.seed)
    np.testing.assert_array_equal(record["w1_n"], [w1_stream(t) for t in record["t_s"]])
    np.testing.assert_array_equal(record["w2_rad"], [w2_stream(t) for t in record["t_s"]])
    assert np.abs(record["v_m_s"]).max() > 1e-3  # pushed sideways by C_s1 w1 alone
    quiet = compose.compose_run(dataclasses.replace(scenario, disturbance=World().disturbance),
                                duration_s=20.0)  # fmt: skip
    state = quiet.core.reset(channels=())
    while state.time_s < 20.0 - 1e-9:
        state = quiet.core.step(Command(0.0, 0.0, thrust))
    assert abs(state.nu[1]) < 1e-9  # no disturbance: straight on


def _docstring_snippet() -> str:
    doc = compose.__doc__
    lines = doc.split("::\n", 1)[1].split("\n\n", 2)
    return "\n".join(line[4:] for line in (lines[0] + "\n\n" + lines[1]).splitlines())


def test_the_documented_hand_stepping_gives_the_record_of_run():
    namespace: dict = {}
    exec(compile(_docstring_snippet(), "auvsim/runs/compose.py docstring", "exec"), namespace)
    by_hand = namespace["record"]
    whole = compose.compose_run("steering", duration_s=20.0).run()
    assert list(by_hand.channels) == list(whole.channels)
    for name, values in whole.channels.items():
        np.testing.assert_array_equal(by_hand[name], values, err_msg=name)
    assert len(whole) == 201  # 0 .. 20 s every 0.1 s


def test_the_core_keeps_a_hand_stepped_record_when_it_diverges(tmp_path):
    run = compose.compose_run("steering", duration_s=5.0)
    core = run.core
    path = tmp_path / "diverged.npz"
    state = core.reset(channels=(), record_path=path)
    thrust = core.start.thrust_n(core.sim.params)
    for _ in range(3):
        state = core.step(Command(0.0, 0.0, thrust))
    with pytest.raises(SimulationDiverged) as caught:
        core.step(Command(0.0, 0.0, math.nan))  # MuJoCo's bad-control warning
    record = caught.value.record
    assert len(record) == 4  # the three good rows and the row of the failing step
    assert record["t_s"][-1] == pytest.approx(state.time_s)
    assert record.metadata["outcome"].startswith("SimulationDiverged")
    assert path.is_file()  # saved as it failed


def test_vehicle_ocean_transect_records_the_ocean(tmp_path):
    assert main(["vehicle", "ocean_transect", "--duration", "5", "--speed-factor", "max",
                 "--gcs", "udpin:127.0.0.1:0", "--out", str(tmp_path)]) == 0  # fmt: skip
    with np.load(tmp_path / "vehicle.npz", allow_pickle=True) as rec:
        for name in ("water_north_m_s", "water_east_m_s", "water_down_m_s", "surface_elevation_m"):
            assert np.abs(rec[name]).max() > 1e-3, name
        assert np.all(np.isfinite(rec["altitude_m"]))  # the 40 m floor


def test_bad_vehicle_options_are_refused_before_anything_opens():
    with pytest.raises(ConfigError, match="start depth"):
        compose.compose_vehicle("steering", depth_m=-1.0)
    with pytest.raises(ConfigError, match="system id 0"):
        compose.compose_vehicle("steering", system_id=0)
    with pytest.raises(ConfigError, match="parameter NOPE: unknown"):
        compose.compose_vehicle("steering", params=[("NOPE", 1.0)])
