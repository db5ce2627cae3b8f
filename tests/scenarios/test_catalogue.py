"""``auvsim run --list``: every shipped scenario file, by the name its commands accept, with
a description; a ``beyond/`` scenario runs by that name."""

from __future__ import annotations

from importlib import resources

from auvsim.cli.main import main
from auvsim.scenarios.bridged import load_bridged_scenario
from auvsim.scenarios.catalogue import catalogue
from auvsim.scenarios.scenario import load_scenario


def _shipped_files() -> set[str]:
    """Every .toml under auvsim/scenarios except campaign specs, relative, without suffix."""
    root = resources.files("auvsim.scenarios")
    out = set()
    for folder in (root, *(p for p in root.iterdir() if p.is_dir() and p.name != "campaigns")):
        prefix = "" if folder == root else f"{folder.name}/"
        out |= {prefix + p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml")}
    return out


def test_the_catalogue_lists_every_shipped_scenario_once_with_a_description():
    entries = catalogue()
    names = [("autopilot/" if e.group == "autopilot" else "") + e.name for e in entries]
    assert sorted(names) == sorted(_shipped_files())
    assert len(set(names)) == len(names)
    for e in entries:
        assert e.description.strip(), e.name
        if e.group == "autopilot":
            assert load_bridged_scenario(e.name).name == e.name
            assert e.commands in (("hil",), ("sitl",))
        else:
            scenario = load_scenario(e.name)
            assert scenario.name == e.name
            campaign = () if scenario.follows_path else ("campaign",)  # campaigns steer only
            assert e.commands == ("run", "vehicle", *campaign)


def test_run_list_prints_every_name_and_a_beyond_scenario_runs_by_name(tmp_path, capsys):
    assert main(["run", "--list"]) == 0
    listed = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in listed] == [e.name for e in catalogue()]
    assert main(["run", "beyond/steering_servo", "--duration", "1", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "beyond" / "steering_servo.npz").is_file()
