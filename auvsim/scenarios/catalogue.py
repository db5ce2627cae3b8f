"""Every shipped scenario by name: what it is, in one line, and which commands take it.

``auvsim run --list`` prints :func:`catalogue`. Names are what the commands accept:
``steering``, ``path_circle``, ``beyond/steering_integral`` (the onboard-law scenarios:
``run``, ``vehicle``, and for the steering ones ``campaign``), ``px4_infante`` (``hil``),
``ardusub_mission`` (``sitl``).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass

from auvsim.scenarios.tomlconfig import shipped_dir

#: Folders of onboard-law scenarios besides the top level, as name prefixes.
ONBOARD_FOLDERS = ("beyond",)
#: The command that flies each autopilot kind.
AUTOPILOT_COMMANDS = {"px4": "hil", "ardusub": "sitl"}


@dataclass(frozen=True)
class Entry:
    """One shipped scenario: its name, group (steering, path, ocean, beyond, autopilot),
    one-line description and the commands that take it."""

    name: str
    group: str
    description: str
    commands: tuple[str, ...]


def onboard_names() -> list[str]:
    """Names of every shipped onboard-law scenario: the top level and ``beyond/...``."""
    root = shipped_dir()
    names = [p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml")]
    for folder in ONBOARD_FOLDERS:
        names += [f"{folder}/{p.name[:-5]}" for p in (root / folder).iterdir()
                  if p.name.endswith(".toml")]  # fmt: skip
    return sorted(names)


def _table(relative: str) -> dict:
    return tomllib.loads((shipped_dir() / f"{relative}.toml").read_text(encoding="utf-8"))


def catalogue() -> list[Entry]:
    """Every shipped scenario, onboard-law ones first, then the autopilot ones."""
    out = []
    for name in onboard_names():
        data = _table(name)
        if name.startswith("beyond/"):
            group = "beyond"
        elif "ocean" in data:
            group = "ocean"
        else:
            group = "path" if "path" in data else "steering"
        # campaigns sample steering scenarios only (auvsim/experiments/campaign.py)
        commands = ("run", "vehicle") if "path" in data else ("run", "vehicle", "campaign")
        out.append(Entry(name, group, data.get("description", ""), commands))
    autopilot = shipped_dir() / "autopilot"
    for path in sorted(p for p in autopilot.iterdir() if p.name.endswith(".toml")):
        name = path.name[:-5]
        data = _table(f"autopilot/{name}")
        command = AUTOPILOT_COMMANDS[data["autopilot"]["kind"]]
        out.append(Entry(name, "autopilot", data.get("description", ""), (command,)))
    return out


def format_catalogue(entries: list[Entry]) -> str:
    """The table ``auvsim run --list`` prints: name, group, commands, description."""
    width = max(len(e.name) for e in entries)
    lines = []
    for e in entries:
        commands = ", ".join(e.commands)
        lines.append(f"{e.name:<{width}}  {e.group:<9}  {commands:<21}  {e.description}")
    return "\n".join(lines)
