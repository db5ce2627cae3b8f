"""One mission, several fliers, side by side: auvsim's own NHSF vehicle, PX4, ArduSub.

A :class:`MissionFlight` is what one flier did with a waypoint mission: auvsim's truth
(position, fins) from its run record, the waypoints the flier reported reached
(MISSION_ITEM_REACHED, record time) and, for an autopilot, its own position estimate
(GLOBAL_POSITION_INT turned into the origin's NED, record time). :func:`flight_metrics`
scores it against the planned track -- the straight legs from where the flight starts
through the waypoints, depth linear along each leg -- and :func:`comparison_table` /
:func:`plot_tracks` put several flights side by side.

Frames: NED [m] from the mission origin, down positive (depth); angles in radians inside,
degrees in the table.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from auvsim.errors import ConfigError
from telemetry.mavlink.messages import ActuatorScaling
from telemetry.record import RunRecord

#: The mission issue 17 names: three waypoints 5-10 m deep, 60 m legs, NED [m]; from a
#: start at the origin heading north its corners are 90 deg.
DEFAULT_WAYPOINTS_NED_M = ((60.0, 0.0, 6.0), (60.0, 60.0, 8.0), (0.0, 60.0, 6.0))

#: The shipped missions by name (issue 28): ``square`` is issue 17's; ``corner135`` turns
#: 135 deg at its second waypoint (east, then back south-west), a waypoint behind the hull.
MISSIONS = {
    "square": DEFAULT_WAYPOINTS_NED_M,
    "corner135": ((60.0, 0.0, 6.0), (60.0, 60.0, 8.0), (20.0, 20.0, 6.0)),
}

#: Issue 17's acceptance: the truth passes within these of every waypoint [m].
HORIZONTAL_TOLERANCE_M = 5.0
DEPTH_TOLERANCE_M = 1.0

#: The rudder's travel [rad] (the servo's ``ctrlrange`` in ``model/infante.xml``); a rudder
#: within 1 % of it counts as at its limit.
RUDDER_LIMIT_RAD = ActuatorScaling().fin_limit_rad
AT_LIMIT_FRACTION = 0.99

#: Issue 28's acceptance per corner: overshoot and time with the rudder at its limit.
CORNER_OVERSHOOT_LIMIT_M = 10.0
CORNER_RUDDER_LIMIT_S = 10.0


@dataclass(frozen=True)
class MissionFlight:
    """One flier's mission, in record time [s] and NED [m] from the origin.

    Attributes
    ----------
    name : str
        Who flew it (a table row, a legend entry).
    t_s, north_m, east_m, down_m, rudder_rad, stern_rad : numpy.ndarray
        The truth, from auvsim's record.
    reached : tuple of (int, float)
        (waypoint index 0.., record time [s]) as the flier reported them.
    estimate : dict of numpy.ndarray, optional
        The flier's own navigation, ``t_s``, ``north_m``, ``east_m``, ``down_m``.
    waypoints_ned_m : tuple of (north, east, down), optional
        The mission it flew, when known.
    """

    name: str
    t_s: np.ndarray
    north_m: np.ndarray
    east_m: np.ndarray
    down_m: np.ndarray
    rudder_rad: np.ndarray
    stern_rad: np.ndarray
    reached: tuple[tuple[int, float], ...] = ()
    estimate: dict | None = field(default=None)
    waypoints_ned_m: tuple[tuple[float, float, float], ...] | None = None


def flight_from_record(
    name: str, record: RunRecord, reached=(), estimate=None, start_s: float | None = None,
    waypoints_ned_m=None,
) -> MissionFlight:  # fmt: skip
    """A :class:`MissionFlight` from a run record (any of ``auvsim run/vehicle/hil/sitl``),
    from ``start_s`` (record time [s]: when the mission was started; default the first row);
    ``waypoints_ned_m``: the mission flown, if known."""
    t = np.asarray(record["t_s"], dtype=float)
    keep = slice(None) if start_s is None else t >= start_s
    if t[keep].size == 0:
        raise ConfigError(f"{name}: no record rows at or after the mission start {start_s} s")
    return MissionFlight(
        name,
        *(np.asarray(record[c], dtype=float)[keep] for c in
          ("t_s", "north_m", "east_m", "down_m", "rudder_rad", "stern_rad")),
        reached=tuple((int(i), float(t)) for i, t in reached),
        estimate=None if estimate is None else {k: np.asarray(v, float)
                                                for k, v in estimate.items()},
        waypoints_ned_m=None if waypoints_ned_m is None else tuple(
            tuple(float(v) for v in wp) for wp in waypoints_ned_m),
    )  # fmt: skip


def load_flight(path: str | Path) -> MissionFlight:
    """A flight from a JSON file: ``{"name", "record": NPZ (relative to the file),
    "start_s": mission start (record time), "reached": [[index, t_s], ...],
    "estimate": {"t_s": [...], "north_m": [...], ...}, "waypoints_ned_m": [[n, e, d], ...]}``
    (``estimate`` and ``waypoints_ned_m`` optional)."""
    path = Path(path)
    try:
        spec = json.loads(path.read_text())
        record = RunRecord.load(path.parent / spec["record"])
        waypoints = spec.get("waypoints_ned_m")
        if waypoints is not None and not all(len(wp) == 3 for wp in waypoints):
            raise ValueError(f"waypoints_ned_m {waypoints!r} are not [north, east, down] each")
        return flight_from_record(
            spec["name"], record, spec.get("reached", ()), spec.get("estimate"),
            spec.get("start_s"), waypoints,
        )  # fmt: skip
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ConfigError(
            f"{path}: not a mission flight ({exc}); expected JSON with 'name', 'record' "
            "(a run record .npz beside it), 'reached' [[index, t_s]], optional 'estimate' "
            "and 'waypoints_ned_m'"
        ) from None


def save_flight(flight: MissionFlight, record: RunRecord, path: str | Path) -> Path:
    """Write ``flight`` as :func:`load_flight` reads it (the record beside it)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    record_path = path.with_suffix(".npz")
    record.save(record_path)
    spec = {"name": flight.name, "record": record_path.name, "start_s": float(flight.t_s[0]),
            "reached": [list(r) for r in flight.reached]}  # fmt: skip
    if flight.estimate is not None:
        spec["estimate"] = {k: v.tolist() for k, v in flight.estimate.items()}
    if flight.waypoints_ned_m is not None:
        spec["waypoints_ned_m"] = [list(wp) for wp in flight.waypoints_ned_m]
    path.write_text(json.dumps(spec))
    return path


def _segment_distances(points, a, b):
    """Distance [m] from each of ``points`` (n, 2) to segment a-b and the fraction along it."""
    ab = b - a
    length2 = float(ab @ ab)
    f = np.clip(((points - a) @ ab) / length2, 0.0, 1.0) if length2 > 0 else np.zeros(len(points))
    return np.linalg.norm(points - (a + f[:, None] * ab), axis=1), f


def track_errors(flight: MissionFlight, waypoints_ned_m, t_end_s: float | None = None):
    """Cross-track distance [m] and depth error [m] (truth minus plan, down positive) of each
    record row up to ``t_end_s``, against the planned legs: from the flight's first position
    through the waypoints, the depth linear along each leg; each row is scored against the
    leg it is flying (the one after the last waypoint it reached) -- or, with no reports,
    the nearest leg."""
    wps = np.asarray(waypoints_ned_m, dtype=float)
    start = np.array([flight.north_m[0], flight.east_m[0], flight.down_m[0]])
    corners = np.vstack([start, wps])
    keep = slice(None) if t_end_s is None else flight.t_s <= t_end_s
    t = flight.t_s[keep]
    xy = np.column_stack([flight.north_m[keep], flight.east_m[keep]])
    down = flight.down_m[keep]
    per_leg = [_segment_distances(xy, corners[i, :2], corners[i + 1, :2])
               for i in range(len(wps))]  # fmt: skip
    distances = np.column_stack([d for d, _ in per_leg])
    depths = np.column_stack([corners[i, 2] + f * (corners[i + 1, 2] - corners[i, 2])
                              for i, (_, f) in enumerate(per_leg)])  # fmt: skip
    if flight.reached:
        times = sorted(tr for _, tr in flight.reached)
        leg = np.minimum(np.searchsorted(times, t, side="right"), len(wps) - 1)
    else:
        leg = np.argmin(distances, axis=1)
    rows = np.arange(len(t))
    return distances[rows, leg], down - depths[rows, leg]


def closest_approaches(flight: MissionFlight, waypoints_ned_m):
    """Per waypoint: (horizontal distance [m] at the closest pass, |depth error| [m] there,
    record time [s]). The closest pass of waypoint i is searched after the closest pass of
    waypoint i-1, so a track that crosses an earlier point later does not count twice."""
    out, k0 = [], 0
    for n, e, d in np.asarray(waypoints_ned_m, dtype=float):
        horizontal = np.hypot(flight.north_m[k0:] - n, flight.east_m[k0:] - e)
        k = k0 + int(np.argmin(horizontal))
        out.append(
            (float(horizontal[k - k0]), float(abs(flight.down_m[k] - d)), float(flight.t_s[k]))
        )
        k0 = k
    return out


def arrivals(flight: MissionFlight, waypoints_ned_m) -> list[float]:
    """Record time [s] the truth arrives at each waypoint: the first row within
    :data:`HORIZONTAL_TOLERANCE_M` of it after the arrival at the one before, else (never
    that close) its closest pass after that arrival."""
    out, k0 = [], 0
    for n, e, _ in np.asarray(waypoints_ned_m, dtype=float):
        horizontal = np.hypot(flight.north_m[k0:] - n, flight.east_m[k0:] - e)
        inside = np.flatnonzero(horizontal <= HORIZONTAL_TOLERANCE_M)
        k = k0 + int(inside[0] if len(inside) else np.argmin(horizontal))
        out.append(float(flight.t_s[k]))
        k0 = k
    return out


def corner_metrics(flight: MissionFlight, waypoints_ned_m, rudder_limit_rad=RUDDER_LIMIT_RAD):
    """Per corner -- every waypoint with a leg after it -- a dict of ``turn_deg`` (the
    heading change of the planned legs there), ``overshoot_m`` and ``rudder_at_limit_s``.

    The legs are those of :func:`track_errors` (from the flight's first position). The
    overshoot is the farthest the truth goes outside the corner between its arrivals at
    the corner and at the next waypoint (:func:`arrivals`): the distance to the outgoing
    leg of the points on the far side of that leg's line from the incoming leg -- flying
    straight on past the corner, or a loop; cutting the corner inside is no overshoot. The
    time with ``|rudder| >= 0.99 rudder_limit_rad`` is counted over the corner's share of
    the flight: from halfway (in time) between the previous arrival (or the start) and the
    corner's, to halfway to the next one.
    """
    wps = np.asarray(waypoints_ned_m, dtype=float)[:, :2]
    start = np.array([[flight.north_m[0], flight.east_m[0]]])
    corners = np.vstack([start, wps])
    xy = np.column_stack([flight.north_m, flight.east_m])
    t = flight.t_s
    passes = arrivals(flight, waypoints_ned_m)
    bounds = [t[0], *passes]
    dt = np.append(np.diff(t), 0.0)
    at_limit = np.abs(flight.rudder_rad) >= AT_LIMIT_FRACTION * rudder_limit_rad
    out = []
    for k in range(len(wps) - 1):
        before, corner, after = corners[k], corners[k + 1], corners[k + 2]
        d_in, d_out = corner - before, after - corner
        cosine = float(d_in @ d_out) / max(float(np.hypot(*d_in) * np.hypot(*d_out)), 1e-12)
        side_of_start = _cross(d_out, before - corner)
        window = (t >= passes[k]) & (t <= passes[k + 1])
        outside = window & (_cross(d_out, xy - corner) * side_of_start <= 0.0)
        distance, _ = _segment_distances(xy[outside], corner, after)
        share = (t >= (bounds[k] + bounds[k + 1]) / 2) & (t < (bounds[k + 1] + bounds[k + 2]) / 2)
        out.append({
            "turn_deg": math.degrees(math.acos(max(-1.0, min(1.0, cosine)))),
            "overshoot_m": float(distance.max()) if len(distance) else 0.0,
            "rudder_at_limit_s": float(dt[share & at_limit].sum()),
        })  # fmt: skip
    return out


def _cross(a, b):
    """z of the 2-D cross product of ``a`` (2,) with each row of ``b`` (n, 2) or (2,)."""
    b = np.asarray(b, dtype=float)
    return a[0] * b[..., 1] - a[1] * b[..., 0]


def _rms(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x))) if len(x) else math.nan


def flight_metrics(flight: MissionFlight, waypoints_ned_m=DEFAULT_WAYPOINTS_NED_M) -> dict:
    """The side-by-side numbers of one flight.

    Returns
    -------
    dict
        ``finished`` (every waypoint reported reached), ``time_to_finish_s`` (the last
        report, from the flight's first row, the mission start; NaN if not finished),
        ``cross_track_rms_m``,
        ``depth_rms_m`` (both up to the finish or the record's end), ``closest`` (per
        waypoint: horizontal m, depth m, t_s), ``all_within_tolerance`` (every closest pass
        within 5 m horizontally and 1 m in depth), ``rudder_rms_deg``,
        ``rudder_rate_rms_deg_s``, ``stern_rms_deg``, ``stern_rate_rms_deg_s`` (activity),
        ``navigation_rms_m`` (horizontal |estimate - truth|; NaN without an estimate),
        ``corners`` (:func:`corner_metrics`), ``corners_within_limits`` (every corner's
        overshoot <= 10 m and rudder at its limit <= 10 s), ``rudder_at_limit_s`` (the
        whole flight).
    """
    n_wp = len(waypoints_ned_m)
    reported = {i for i, _ in flight.reached}
    finished = reported >= set(range(n_wp))
    t_finish = max(t for _, t in flight.reached) if finished else math.nan
    t_finish_from_start = t_finish - flight.t_s[0]
    cross, depth = track_errors(flight, waypoints_ned_m, None if not finished else t_finish)
    closest = closest_approaches(flight, waypoints_ned_m)
    dt = np.diff(flight.t_s)
    ok = dt > 0

    def activity(angle):
        return _rms(np.degrees(angle)), _rms(np.degrees(np.diff(angle)[ok] / dt[ok]))

    rudder_rms, rudder_rate = activity(flight.rudder_rad)
    stern_rms, stern_rate = activity(flight.stern_rad)
    nav = math.nan
    if flight.estimate is not None and len(flight.estimate["t_s"]):
        est = flight.estimate
        inside = (est["t_s"] >= flight.t_s[0]) & (est["t_s"] <= flight.t_s[-1])
        tn = est["t_s"][inside]
        north = est["north_m"][inside] - np.interp(tn, flight.t_s, flight.north_m)
        east = est["east_m"][inside] - np.interp(tn, flight.t_s, flight.east_m)
        nav = _rms(np.hypot(north, east))
    corners = corner_metrics(flight, waypoints_ned_m)
    at_limit = np.abs(flight.rudder_rad) >= AT_LIMIT_FRACTION * RUDDER_LIMIT_RAD
    return {
        "finished": finished,
        "time_to_finish_s": float(t_finish_from_start),
        "cross_track_rms_m": _rms(cross),
        "depth_rms_m": _rms(depth),
        "closest": closest,
        "all_within_tolerance": all(
            h <= HORIZONTAL_TOLERANCE_M and d <= DEPTH_TOLERANCE_M for h, d, _ in closest
        ),  # fmt: skip
        "rudder_rms_deg": rudder_rms,
        "rudder_rate_rms_deg_s": rudder_rate,
        "stern_rms_deg": stern_rms,
        "stern_rate_rms_deg_s": stern_rate,
        "navigation_rms_m": nav,
        "corners": corners,
        "corners_within_limits": all(
            c["overshoot_m"] <= CORNER_OVERSHOOT_LIMIT_M
            and c["rudder_at_limit_s"] <= CORNER_RUDDER_LIMIT_S
            for c in corners
        ),
        "rudder_at_limit_s": float(np.append(dt, 0.0)[at_limit].sum()),
    }


def comparison_table(flights, waypoints_ned_m=DEFAULT_WAYPOINTS_NED_M) -> str:
    """A Markdown table, one row per flight, of :func:`flight_metrics` (per corner: the
    overshoot and the time with the rudder at its limit, :func:`corner_metrics`)."""
    head = ("| flier | reached | finish [s] | closest pass per waypoint: horizontal / depth [m] "
            "| cross-track RMS [m] | depth RMS [m] | corner overshoot [m] "
            "| rudder at its limit per corner [s] | rudder RMS [°] / rate RMS [°/s] "
            "| stern RMS [°] / rate RMS [°/s] | navigation RMS [m] |")  # fmt: skip
    lines = [head, "|" + "---|" * 11]
    for flight in flights:
        m = flight_metrics(flight, waypoints_ned_m)
        passes = ", ".join(f"{h:.1f} / {d:.2f}" for h, d, _ in m["closest"])
        overshoot = ", ".join(f"{c['overshoot_m']:.1f}" for c in m["corners"])
        at_limit = ", ".join(f"{c['rudder_at_limit_s']:.1f}" for c in m["corners"])
        # no estimate in the flight: auvsim's vehicle flies on the truth; an autopilot's
        # flight may have been saved without its estimate
        nav = "—" if math.isnan(m["navigation_rms_m"]) else f"{m['navigation_rms_m']:.2f}"
        lines.append(
            f"| {flight.name} | {len({i for i, _ in flight.reached})}/{len(waypoints_ned_m)} "
            f"| {m['time_to_finish_s']:.1f} | {passes} | {m['cross_track_rms_m']:.2f} "
            f"| {m['depth_rms_m']:.2f} | {overshoot} | {at_limit} "
            f"| {m['rudder_rms_deg']:.1f} / {m['rudder_rate_rms_deg_s']:.1f} "
            f"| {m['stern_rms_deg']:.1f} / {m['stern_rate_rms_deg_s']:.1f} | {nav} |"
        )
    return "\n".join(lines)


def plot_tracks(flights, path: str | Path, waypoints_ned_m=DEFAULT_WAYPOINTS_NED_M) -> Path:
    """A figure of the flights' tracks (east right, north up) over the waypoints and their
    depth against time; written to ``path`` (PNG)."""
    from auvsim.experiments.figures import plt, save_figure  # pyplot on the Agg backend

    wps = np.asarray(waypoints_ned_m, dtype=float)
    fig, (top, side) = plt.subplots(1, 2, figsize=(11, 4.8), width_ratios=(1, 1.3))
    for flight in flights:
        top.plot(flight.east_m, flight.north_m, label=flight.name)
        side.plot(flight.t_s - flight.t_s[0], flight.down_m, label=flight.name)
    for i, (n, e, d) in enumerate(wps):
        top.add_patch(plt.Circle((e, n), HORIZONTAL_TOLERANCE_M, fill=False, ls="--", color="k"))
        top.annotate(f"wp{i + 1} ({d:g} m)", (e, n), textcoords="offset points", xytext=(6, 6))
    top.plot(wps[:, 1], wps[:, 0], "k+")
    top.set(xlabel="east [m]", ylabel="north [m]", aspect="equal", title="tracks (truth)")
    side.invert_yaxis()
    side.set(xlabel="time from start [s]", ylabel="depth [m]", title="depth (truth)")
    top.legend(fontsize=8)
    return save_figure(fig, path)


def fly_with_auvsim(
    waypoints_ned_m=DEFAULT_WAYPOINTS_NED_M,
    *,
    start_depth_m: float = 0.0,
    start_yaw_rad: float = 0.0,
    speed_m_s: float = 2.0,
    max_duration_s: float = 600.0,
    origin=None,
):
    """auvsim's own vehicle (:class:`auvsim.runs.gcs_vehicle.SimulatedVehicle`, the NHSF
    laws and Serret-Frenet guidance) flies the mission from (0, 0, ``start_depth_m``), as
    fast as it computes, until the mission completes or ``max_duration_s``.

    Returns (:class:`MissionFlight`, its :class:`telemetry.record.RunRecord`); its
    navigation is the truth (no estimate).
    """
    from auvsim.physics.simulator import Simulator
    from auvsim.physics.vehicle import load_vehicle
    from auvsim.runs.gcs_vehicle import SimulatedVehicle, run_vehicle
    from telemetry.gcs.mission import MissionState, item_from_ned_m
    from telemetry.mavlink.geodesy import DEFAULT_ORIGIN

    origin = DEFAULT_ORIGIN if origin is None else origin
    vehicle = SimulatedVehicle(
        Simulator(load_vehicle()), speed_m_s=speed_m_s,
        start_position_ned_m=(0.0, 0.0, start_depth_m), start_yaw_rad=start_yaw_rad,
        origin=origin,
    )  # fmt: skip
    items = [item_from_ned_m(i, wp, origin) for i, wp in enumerate(waypoints_ned_m)]
    vehicle.fly_mission(items, "the mission")
    record = run_vehicle(
        vehicle, None, speed_factor=None, duration_s=max_duration_s,
        should_stop=lambda: vehicle.mission_state == MissionState.COMPLETE,
    )  # fmt: skip
    reached = [(e["seq"], e["t_s"]) for e in record.metadata["events"] if e["event"] == "reached"]
    flight = flight_from_record(
        "auvsim NHSF (auvsim vehicle)", record, reached, waypoints_ned_m=waypoints_ned_m
    )
    return flight, record
