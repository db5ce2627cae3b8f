"""Autopilot configuration files shipped with auvsim, and installing them.

- ``px4/22001_auvsim_infante``: a PX4 SITL airframe for INFANTE (fixed-wing control
  allocation: stern plane on output 2, rudder on output 3, propeller on output 4), the
  outputs :class:`telemetry.autopilots.px4_hil_actuators.HilChannelMap` expects by default.
- ``px4/22002_auvsim_infante_fw``: the same outputs on PX4's fixed-wing modules, so that
  PX4's own mission engine flies missions (docs/px4.md, "Missions").
- ``ardusub/infante.parm``: ArduSub parameters (SimpleROV-5 frame, demixed by
  :class:`telemetry.autopilots.ardupilot_json.SubFinMixer`).
- ``ardusub/infante_mission.parm``: ArduSub's yaw and horizontal position gains for AUTO,
  loaded after ``infante.parm``.
- ``ardusub/infante_mission.waypoints``: three waypoints 6-8 m deep, 60 m legs, from the
  default origin (docs/ardusub.md, "Missions").
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

HERE = Path(__file__).resolve().parent
PX4_AIRFRAME = HERE / "px4" / "22001_auvsim_infante"
PX4_AUTOSTART = 22001
#: The airframe for missions (fixed-wing guidance), installed beside PX4_AIRFRAME.
PX4_MISSION_AIRFRAME = HERE / "px4" / "22002_auvsim_infante_fw"
PX4_MISSION_AUTOSTART = 22002
ARDUSUB_PARAMS = HERE / "ardusub" / "infante.parm"
#: Parameters for AUTO missions, loaded after ARDUSUB_PARAMS.
ARDUSUB_MISSION_PARAMS = HERE / "ardusub" / "infante_mission.parm"
#: The three-waypoint mission of issue 17 (QGC WPL 110, MAVProxy's ``wp load``).
ARDUSUB_MISSION = HERE / "ardusub" / "infante_mission.waypoints"


def install_px4_airframe(px4_etc: str | Path, dest: str | Path) -> Path:
    """Copy PX4's ROMFS ``etc`` to ``dest/etc`` and add the INFANTE airframes to it.

    Returns the new ``etc`` directory.

    Raises
    ------
    FileNotFoundError
        ``px4_etc`` has no ``init.d-posix/airframes`` folder.
    """
    source = Path(px4_etc)
    if not (source / "init.d-posix" / "airframes").is_dir():
        raise FileNotFoundError(
            f"{source} is not PX4's etc folder: it has no init.d-posix/airframes"
        )
    etc = Path(dest) / "etc"
    if etc.exists():
        _writable(etc)
        shutil.rmtree(etc)
    shutil.copytree(source, etc)
    _writable(etc)
    for airframe in (PX4_AIRFRAME, PX4_MISSION_AIRFRAME):
        shutil.copy(airframe, etc / "init.d-posix" / "airframes" / airframe.name)
    return etc


def prepare_px4(px4_dir: str | Path, dest: str | Path) -> tuple[Path, Path]:
    """A scratch PX4 SITL installation in ``dest``: ``etc`` with the INFANTE airframe and
    ``bin`` with the ``px4`` binary and its ``px4-<module>`` command links (PX4's startup
    script calls them through ``PATH``).

    ``px4_dir`` holds ``bin/px4`` and ``etc`` (a ``px4_sitl`` build's ``build/px4_sitl_*``
    folder, or ``../shared/autopilots/px4``). Returns ``(bin, etc)``; start PX4 with
    ``PATH=BIN:$PATH PX4_SYS_AUTOSTART=22001 BIN/px4 -d ETC`` from a scratch directory.
    """
    px4_dir = Path(px4_dir)
    binary = px4_dir / "bin" / "px4"
    if not binary.is_file():
        raise FileNotFoundError(f"{px4_dir} has no bin/px4 (expected a PX4 SITL build folder)")
    etc = install_px4_airframe(px4_dir / "etc", dest)
    bin_dir = Path(dest) / "bin"
    if bin_dir.exists():
        shutil.rmtree(bin_dir)
    bin_dir.mkdir(parents=True)
    (bin_dir / "px4").symlink_to(binary.resolve())
    for command in px4_dir.joinpath("bin").glob("px4-*"):
        if command.suffix == ".sh":
            shutil.copy(command, bin_dir / command.name)
        else:
            (bin_dir / command.name).symlink_to(binary.resolve())
    return bin_dir, etc


def _writable(root: Path) -> None:
    """Add the owner's write bit everywhere below ``root`` (copies of read-only trees)."""
    for path in [root, *root.rglob("*")]:
        if not path.is_symlink():
            path.chmod(path.stat().st_mode | 0o200)


def px4_launch(
    px4_dir: str | Path, scratch: str | Path, autostart: int = PX4_AUTOSTART
) -> tuple[list[str], Path, dict]:
    """How to start PX4 SITL with the INFANTE airframe ``autostart`` (:data:`PX4_AUTOSTART`
    or :data:`PX4_MISSION_AUTOSTART`) from a scratch installation in ``scratch``
    (:func:`prepare_px4`): ``(argv, cwd, env)`` for :class:`subprocess.Popen` (``cwd`` =
    ``scratch/work``, where PX4 writes its parameters and logs)."""
    bin_dir, etc = prepare_px4(px4_dir, scratch)
    work = Path(scratch) / "work"
    work.mkdir(exist_ok=True)
    env = {
        **os.environ,
        "PATH": f"{bin_dir}:{os.environ.get('PATH', '')}",
        "PX4_SYS_AUTOSTART": str(autostart),
    }
    return [str(bin_dir / "px4"), "-d", str(etc)], work, env
