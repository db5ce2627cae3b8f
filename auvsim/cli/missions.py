"""``auvsim missions``: one waypoint mission flown by several fliers, side by side.

auvsim's own NHSF vehicle flies the mission here (as ``auvsim vehicle`` does); flights of
the same mission by PX4 or ArduSub (``FLIGHT.json``, written by the SITL tests or by
:func:`auvsim.experiments.missions.save_flight`) are read and put beside it: a Markdown
table (``DIR/missions.md``) and a figure of the tracks (``DIR/tracks.png``).
"""

from __future__ import annotations

import math
from pathlib import Path

from auvsim.errors import ConfigError
from auvsim.experiments import missions


def _waypoint(text: str) -> tuple[float, float, float]:
    expected = "expected NORTH,EAST,DEPTH: finite metres, DEPTH >= 0"
    try:
        north, east, depth = (float(v) for v in text.split(","))
    except ValueError:
        raise ConfigError(f"--waypoint {text!r}: {expected}") from None
    if not all(math.isfinite(v) for v in (north, east, depth)) or depth < 0:
        raise ConfigError(f"--waypoint {text!r}: {expected}")
    return north, east, depth


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "missions", help="fly a waypoint mission with auvsim's vehicle beside autopilot flights"
    )
    parser.add_argument(
        "flights", nargs="*", type=Path, metavar="FLIGHT.json",
        help="flights of the same mission by other fliers (PX4, ArduSub)",
    )  # fmt: skip
    parser.add_argument(
        "--mission", choices=sorted(missions.MISSIONS),
        help="a shipped mission: " + "; ".join(
            f"{name} " + " ".join(",".join(f"{v:g}" for v in wp) for wp in wps)
            for name, wps in missions.MISSIONS.items())
        + " (default: the one the flights flew, else square)",
    )  # fmt: skip
    parser.add_argument(
        "--waypoint", action="append", type=str, metavar="N,E,D",
        help="a waypoint, NED [m] from the origin (repeat; instead of --mission)",
    )  # fmt: skip
    parser.add_argument("--depth", type=float, default=6.0, help="auvsim's start depth [m]")
    parser.add_argument("--speed", type=float, default=2.0, help="cruise speed [m/s]")
    parser.add_argument("--max-duration", type=float, default=600.0,
                        help="longest flight of auvsim's vehicle [s]")  # fmt: skip
    parser.add_argument("--out", type=Path, default=Path("runs/missions"), help="output folder")
    parser.set_defaults(func=_missions)


def _chosen_waypoints(args, others):
    """The mission of ``--waypoint``/``--mission``, else the flights' own; each flight that
    says which mission it flew must have flown that one."""
    if args.waypoint is not None and args.mission is not None:
        raise ConfigError("--waypoint and --mission: give one of them")
    flown = {f.waypoints_ned_m for f in others if f.waypoints_ned_m is not None}
    if args.waypoint is not None:
        waypoints = tuple(_waypoint(w) for w in args.waypoint)
    elif args.mission is not None:
        waypoints = missions.MISSIONS[args.mission]
    elif len(flown) == 1:
        waypoints = next(iter(flown))
    else:
        waypoints = missions.DEFAULT_WAYPOINTS_NED_M
    for path, flight in zip(args.flights, others, strict=True):
        if flight.waypoints_ned_m is not None and not _same(flight.waypoints_ned_m, waypoints):
            raise ConfigError(
                f"{path}: flew the waypoints {list(flight.waypoints_ned_m)}, not the mission "
                f"scored here {list(waypoints)} (choose it with --mission or --waypoint)"
            )
    return tuple(tuple(float(v) for v in wp) for wp in waypoints)


def _same(a, b, tolerance_m: float = 0.01) -> bool:
    return len(a) == len(b) and all(
        abs(x - y) <= tolerance_m
        for p, q in zip(a, b, strict=True)
        for x, y in zip(p, q, strict=True)
    )


def _missions(args) -> int:
    if not (math.isfinite(args.max_duration) and args.max_duration > 0):
        raise ConfigError(f"--max-duration {args.max_duration}: expected a finite value > 0 s")
    if not (math.isfinite(args.depth) and args.depth >= 0):
        raise ConfigError(f"--depth {args.depth}: expected a start depth >= 0 m")
    if not math.isfinite(args.speed):
        raise ConfigError(f"--speed {args.speed}: expected a finite speed [m/s]")
    others = [missions.load_flight(path) for path in args.flights]
    waypoints = _chosen_waypoints(args, others)
    own, record = missions.fly_with_auvsim(
        waypoints, start_depth_m=args.depth, speed_m_s=args.speed,
        max_duration_s=args.max_duration,
    )  # fmt: skip
    missions.save_flight(own, record, args.out / "auvsim.json")
    flights = [own, *others]
    table = missions.comparison_table(flights, waypoints)
    (args.out / "missions.md").write_text(table + "\n")
    figure = missions.plot_tracks(flights, args.out / "tracks.png", waypoints)
    print(table)
    print(f"\n  table  {args.out / 'missions.md'}\n  figure {figure}\n"
          f"  flight {args.out / 'auvsim.json'}")  # fmt: skip
    return 0
