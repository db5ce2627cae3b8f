"""``python -m telemetry.autopilots PX4_DIR DEST``: a scratch PX4 SITL with the INFANTE
airframe in DEST; prints how to start it."""

from __future__ import annotations

import sys

from telemetry.autopilots import PX4_AUTOSTART, prepare_px4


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
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
