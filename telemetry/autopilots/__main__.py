"""``python -m telemetry.autopilots PX4_DIR DEST``: a scratch PX4 SITL with the INFANTE
airframes in DEST; prints how to start it (22001; 22002 flies missions on a build with the
fixed-wing modules, docs/px4.md "Missions")."""

from __future__ import annotations

import sys

from telemetry.autopilots import PX4_AUTOSTART, PX4_MISSION_AUTOSTART, prepare_px4


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: python -m telemetry.autopilots PX4_DIR DEST", file=sys.stderr)
        print("  PX4_DIR holds bin/px4 and etc/ (a px4_sitl build folder)", file=sys.stderr)
        return 2
    try:
        bin_dir, etc = prepare_px4(argv[0], argv[1])
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"cd {argv[1]} && PATH={bin_dir}:$PATH PX4_SYS_AUTOSTART={PX4_AUTOSTART} px4 -d {etc}")
    print(f"# missions (px4-full, fixed wing): PX4_SYS_AUTOSTART={PX4_MISSION_AUTOSTART}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
