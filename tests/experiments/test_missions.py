"""Mission scores against hand-built flights whose answers are known by construction,
and auvsim's own vehicle flying issue 17's mission."""

import json
import math

import numpy as np
import pytest

from auvsim.cli.main import main
from auvsim.errors import ConfigError
from auvsim.experiments import missions
from telemetry.record import RunRecord

WAYPOINTS = ((60.0, 0.0, 6.0), (60.0, 60.0, 8.0), (0.0, 60.0, 6.0))


def _along_legs(offset_m=0.0, depth_offset_m=0.0, speed=2.0, dt=0.1):
    """A flight exactly on the legs from (0, 0, 6), shifted ``offset_m`` to the right of
    each leg and ``depth_offset_m`` deeper, depth linear along each leg."""
    corners = np.array([(0.0, 0.0, 6.0), *WAYPOINTS])
    rows, reached, t = [(-dt, 0.0, 0.0, 6.0)], [], 0.0  # the planned legs start here
    for i in range(3):
        a, b = corners[i], corners[i + 1]
        d = b[:2] - a[:2]
        length = float(np.hypot(*d))
        right = np.array([-d[1], d[0]]) / length * -1.0  # NED: right of travel = (−dE, dN)
        steps = int(round(length / speed / dt))
        for k in range(steps):
            f = k / steps
            xy = a[:2] + f * d + offset_m * right
            rows.append((t, *xy, a[2] + f * (b[2] - a[2]) + depth_offset_m))
            t += dt
        reached.append((i, t))
    rows.append((t, *(corners[-1][:2] + offset_m * right), corners[-1][2] + depth_offset_m))
    a = np.array(rows)
    n = len(a)
    rudder = np.radians(2.0) * np.sin(a[:, 0])  # rate amplitude 2 deg/s
    record = RunRecord({"t_s": a[:, 0], "north_m": a[:, 1], "east_m": a[:, 2], "down_m": a[:, 3],
                        "rudder_rad": rudder, "stern_rad": np.zeros(n)})  # fmt: skip
    return record, reached


def test_a_flight_on_the_legs_scores_zero_and_an_offset_scores_the_offset():
    record, reached = _along_legs()
    exact = missions.flight_metrics(missions.flight_from_record("x", record, reached), WAYPOINTS)
    assert exact["finished"] and exact["all_within_tolerance"]
    assert exact["cross_track_rms_m"] < 1e-9 and exact["depth_rms_m"] < 1e-9
    assert exact["time_to_finish_s"] == pytest.approx(reached[-1][1] - record["t_s"][0])
    record, reached = _along_legs(offset_m=3.0, depth_offset_m=0.5)
    off = missions.flight_metrics(missions.flight_from_record("y", record, reached), WAYPOINTS)
    # every row but the first (at the start, on the plan) is off by exactly the offsets
    assert off["cross_track_rms_m"] == pytest.approx(3.0, rel=2e-3)
    assert off["depth_rms_m"] == pytest.approx(0.5, rel=2e-3)
    # the shifted legs end 3 m to the right of each waypoint (one 0.2 m step short)
    assert [h for h, _, _ in off["closest"]] == pytest.approx([3.0, 3.0, 3.0], abs=0.25)
    assert all(d == pytest.approx(0.5) for _, d, _ in off["closest"])
    assert off["all_within_tolerance"]


def test_beyond_the_tolerances_is_not_within():
    record, reached = _along_legs(offset_m=5.5)
    far = missions.flight_metrics(missions.flight_from_record("z", record, reached), WAYPOINTS)
    assert not far["all_within_tolerance"]
    record, reached = _along_legs(depth_offset_m=1.2)
    deep = missions.flight_metrics(missions.flight_from_record("z", record, reached), WAYPOINTS)
    assert not deep["all_within_tolerance"]


def test_unfinished_flights_and_activity_and_navigation_error():
    record, reached = _along_legs()
    flight = missions.flight_from_record("x", record, reached[:2])
    m = missions.flight_metrics(flight, WAYPOINTS)
    assert not m["finished"] and math.isnan(m["time_to_finish_s"])
    # rudder = 2° sin t: RMS 2/√2 °, rate 2 cos t °/s: RMS 2/√2 °/s (many periods)
    assert m["rudder_rms_deg"] == pytest.approx(math.sqrt(2.0), rel=0.01)
    assert m["rudder_rate_rms_deg_s"] == pytest.approx(math.sqrt(2.0), rel=0.01)
    assert math.isnan(m["navigation_rms_m"])
    estimate = {"t_s": record["t_s"][::5], "north_m": record["north_m"][::5] + 3.0,
                "east_m": record["east_m"][::5] - 4.0, "down_m": record["down_m"][::5]}  # fmt: skip
    flight = missions.flight_from_record("x", record, reached, estimate)
    assert missions.flight_metrics(flight, WAYPOINTS)["navigation_rms_m"] == pytest.approx(5.0)


def test_a_flight_file_round_trips_and_a_bad_one_names_itself(tmp_path):
    record, reached = _along_legs()
    estimate = {"t_s": [0.0, 1.0], "north_m": [0.0, 2.0], "east_m": [0.0, 0.0], "down_m": [6, 6]}
    flight = missions.flight_from_record("ArduSub", record, reached, estimate)
    path = missions.save_flight(flight, record, tmp_path / "sub.json")
    back = missions.load_flight(path)
    assert back.name == "ArduSub" and back.reached == flight.reached
    late = missions.save_flight(
        missions.flight_from_record("late", record, reached, start_s=10.0), record,
        tmp_path / "late.json",
    )  # fmt: skip
    assert 10.0 <= missions.load_flight(late).t_s[0] < 10.2  # the mission start kept
    np.testing.assert_array_equal(back.north_m, flight.north_m)
    np.testing.assert_array_equal(back.estimate["north_m"], [0.0, 2.0])
    (tmp_path / "bad.json").write_text(json.dumps({"name": "x"}))
    with pytest.raises(ConfigError, match=r"bad\.json: not a mission flight.*'record'"):
        missions.load_flight(tmp_path / "bad.json")


def test_auvsim_vehicle_flies_issue_17s_mission_within_its_tolerances(tmp_path, capsys):
    """The acceptance of issue 17 item 4 (5 m / 1 m of each waypoint, every one reported),
    met by auvsim's own NHSF vehicle, through the command a user runs."""
    other, reached = _along_legs(offset_m=1.0)
    missions.save_flight(missions.flight_from_record("stand-in", other, reached), other,
                         tmp_path / "in" / "other.json")  # fmt: skip
    out = tmp_path / "out"
    assert main(["missions", str(tmp_path / "in" / "other.json"), "--out", str(out)]) == 0
    table = (out / "missions.md").read_text()
    assert "| auvsim NHSF (auvsim vehicle) | 3/3 |" in table and "| stand-in | 3/3 |" in table
    assert (out / "tracks.png").stat().st_size > 10_000
    own = missions.load_flight(out / "auvsim.json")
    m = missions.flight_metrics(own, WAYPOINTS)
    assert m["finished"] and m["all_within_tolerance"], m["closest"]
    # the legs are 60 m at 2 m/s: about 30 s each, the corners cut by the spline
    assert 80.0 < m["time_to_finish_s"] < 120.0
    assert "missions.md" in capsys.readouterr().out


def test_a_bad_waypoint_is_named(tmp_path, capsys):
    assert main(["missions", "--waypoint", "60,0", "--out", str(tmp_path / "o")]) == 2
    assert "--waypoint '60,0': expected NORTH,EAST,DEPTH" in capsys.readouterr().err


def _polyline_flight(points, speed=2.0, dt=0.1, depth=6.0):
    """A record flown at ``speed`` along straight segments through ``points`` (N, E)."""
    rows, t = [], 0.0
    for a, b in zip(points[:-1], points[1:], strict=True):
        a, b = np.asarray(a, float), np.asarray(b, float)
        steps = max(1, int(round(np.hypot(*(b - a)) / speed / dt)))
        for k in range(steps):
            rows.append((t, *(a + (b - a) * k / steps)))
            t += dt
    rows.append((t, *points[-1]))
    a = np.array(rows)
    n = len(a)
    return RunRecord({"t_s": a[:, 0], "north_m": a[:, 1], "east_m": a[:, 2],
                      "down_m": np.full(n, depth), "rudder_rad": np.zeros(n),
                      "stern_rad": np.zeros(n)})  # fmt: skip


def test_corner_overshoot_is_how_far_the_track_goes_outside_the_corner():
    # 7 m straight on past the 90 deg corner at (60, 0), back to the outgoing leg 7 m along
    # it, then on: the farthest point outside is (67, 0), 7 m from the outgoing leg.
    record = _polyline_flight([(0, 0), (67, 0), (60, 7), (60, 60), (0, 60)])
    flight = missions.flight_from_record("x", record)
    corners = missions.corner_metrics(flight, WAYPOINTS)
    assert [c["turn_deg"] for c in corners] == pytest.approx([90.0, 90.0])
    assert corners[0]["overshoot_m"] == pytest.approx(7.0, abs=0.05)
    assert corners[1]["overshoot_m"] == pytest.approx(0.0, abs=1e-9)
    # cutting a corner inside is no overshoot
    cut = missions.flight_from_record("cut", _polyline_flight([(0, 0), (50, 0), (60, 10),
                                                               (60, 60), (0, 60)]))  # fmt: skip
    assert missions.corner_metrics(cut, WAYPOINTS)[0]["overshoot_m"] < 1e-9


def test_time_at_the_rudder_limit_is_counted_per_corner():
    record = _polyline_flight([(0, 0), (60, 0), (60, 60), (0, 60)])
    t = record["t_s"]
    rudder = np.zeros(len(t))
    rudder[(t >= 28.0) & (t < 32.0)] = -missions.RUDDER_LIMIT_RAD  # 4 s at the first corner
    rudder[(t >= 58.0) & (t < 60.0)] = 0.995 * missions.RUDDER_LIMIT_RAD  # 2 s at the second
    rudder[(t >= 80.0) & (t < 81.0)] = 0.9 * missions.RUDDER_LIMIT_RAD  # below the limit
    record = RunRecord({**{k: record[k] for k in record.channels}, "rudder_rad": rudder})
    m = missions.flight_metrics(missions.flight_from_record("x", record), WAYPOINTS)
    assert [c["rudder_at_limit_s"] for c in m["corners"]] == pytest.approx([4.0, 2.0], abs=0.11)
    assert m["rudder_at_limit_s"] == pytest.approx(6.0, abs=0.2) and m["corners_within_limits"]


def test_the_shipped_missions_turn_90_and_135_deg():
    for name, turns in (("square", [90.0, 90.0]), ("corner135", [90.0, 135.0])):
        record = _polyline_flight([(0, 0), *(wp[:2] for wp in missions.MISSIONS[name])])
        flight = missions.flight_from_record(name, record)
        corners = missions.corner_metrics(flight, missions.MISSIONS[name])
        assert [c["turn_deg"] for c in corners] == pytest.approx(turns), name


def test_a_loop_back_to_a_corner_keeps_the_overshoot_of_the_first_arrival():
    # Past the corner by 12 m, a loop back that passes closer (0.5 m) than the first
    # arrival, then on: the overshoot counts from the arrival (within 5 m), not the
    # closer pass on the way back.
    record = _polyline_flight([(0, 0), (59, 0), (72, 0), (72, 6), (60.2, 0.5), (60, 60), (0, 60)])
    flight = missions.flight_from_record("loop", record)
    assert missions.closest_approaches(flight, WAYPOINTS)[0][0] < 0.6
    assert missions.corner_metrics(flight, WAYPOINTS)[0]["overshoot_m"] == pytest.approx(
        12.0, abs=0.05
    )


def _ground_station(record, reached_seq_ms, time_offset_s):
    """What a ground station heard of a flight along ``record``: GLOBAL_POSITION_INT at
    5 Hz (the truth, ``time_boot_ms`` = (sim time + offset) * 1000) and the
    MISSION_ITEM_REACHED rows given."""
    from types import SimpleNamespace

    from telemetry.mavlink.geodesy import DEFAULT_ORIGIN, flat_earth_lat_lon

    positions, altitudes = [], []
    for k in range(0, len(record["t_s"]), 2):
        ms = int(round((record["t_s"][k] + time_offset_s) * 1000))
        lat, lon = flat_earth_lat_lon(record["north_m"][k], record["east_m"][k],
                                      *DEFAULT_ORIGIN[:2])  # fmt: skip
        positions.append((ms, int(round(lat * 1e7)), int(round(lon * 1e7)), 0, 0))
        altitudes.append((ms, int(round(-record["down_m"][k] * 1000)), 0))
    return SimpleNamespace(positions=positions, altitudes=altitudes, reached=reached_seq_ms)


def test_both_autopilots_flights_are_saved_and_put_beside_auvsims_in_one_table(tmp_path):
    """The SITL tests' flight format (tests/telemetry/autopilots/sitl_helpers.py) for
    ArduSub (item 0 is home, its clock is auvsim's; a repeated report keeps the first) and
    PX4 (item 0 is the first waypoint, time_boot_ms 1 s ahead): ``auvsim missions`` reads
    both into one table with auvsim's NHSF row, each 3/3 at the reported times."""
    from tests.telemetry.autopilots.sitl_helpers import mission_flight, save_mission_flight

    record, reached = _along_legs(offset_m=1.0)
    ms = [int(t * 1000) for _, t in reached]
    sub = _ground_station(record, [(ms[0], 1), (ms[1], 2), (ms[2], 3), (ms[2] + 900, 3)], 0.0)
    px4 = _ground_station(record, [(m + 1000, i) for i, m in enumerate(ms)], 1.0)
    paths = []
    for name, gcs, offsets in (
        ("ArduSub AUTO", sub, (0.0, 1)),
        ("PX4 AUTO.MISSION", px4, (1.0, 0)),
    ):
        flight = mission_flight(name, record, gcs, 0.0, time_offset_s=offsets[0],
                                seq_offset=offsets[1], waypoints_ned_m=WAYPOINTS)  # fmt: skip
        assert flight.reached == tuple((i, pytest.approx(t, abs=1e-3)) for i, t in reached)
        assert missions.flight_metrics(flight, WAYPOINTS)["navigation_rms_m"] < 0.05
        paths.append(save_mission_flight(flight, record, tmp_path / f"{name[:3]}.json"))
    out = tmp_path / "table"
    assert main(["missions", "--mission", "square", *map(str, paths), "--out", str(out)]) == 0
    rows = [r for r in (out / "missions.md").read_text().splitlines()[2:] if r.startswith("| ")]
    assert [r.split(" | ")[0][2:] for r in rows] == [
        "auvsim NHSF (auvsim vehicle)", "ArduSub AUTO", "PX4 AUTO.MISSION"
    ]  # fmt: skip
    assert all(r.split(" | ")[1] == "3/3" for r in rows)
    # the last column: auvsim's vehicle carries no estimate ("—"), the autopilots' flights
    # theirs (a few centimetres here: the estimate is the record's own track)
    navigation = [r.rstrip(" |").split(" | ")[-1] for r in rows]
    assert navigation[0] == "—" and all(float(n) < 0.05 for n in navigation[1:])


def _flight(t, north, east, rudder=None):
    n = len(t)
    rudder = np.zeros(n) if rudder is None else rudder
    return missions.flight_from_record("x", RunRecord({
        "t_s": np.asarray(t, dtype=float), "north_m": np.asarray(north, dtype=float),
        "east_m": np.asarray(east, dtype=float), "down_m": np.zeros(n),
        "rudder_rad": rudder, "stern_rad": np.zeros(n)}))  # fmt: skip


def test_a_pass_exactly_at_the_tolerance_is_the_arrival():
    """Rows 0 m, then exactly 5 m (hypot(3, 4)) from the waypoint, then 3.2 m: the arrival
    is the 5 m row, the tolerance being inclusive (docs: "within 5 m")."""
    flight = _flight([0.0, 1.0, 2.0], [0.0, 57.0, 61.0], [0.0, 4.0, 3.0])
    assert missions.arrivals(flight, [(60.0, 0.0, 0.0)]) == [1.0]


def test_the_corners_shares_of_the_flight_do_not_overlap():
    """Rudder at its limit throughout, 1 s rows along legs of 100 m at 1 m/s: arrivals at
    95, 195, 295 s (5 m short); corner 1 owns [47.5, 145) s = rows 48..144 = 97 s, corner 2
    [145, 245) s = 100 s (a row on a boundary counted once)."""
    t = np.arange(0.0, 301.0)
    north = np.where(t <= 100, t, np.where(t <= 200, 100.0, 300.0 - t))
    east = np.clip(t - 100.0, 0.0, 100.0)
    rudder = np.full(len(t), missions.RUDDER_LIMIT_RAD)
    flight = _flight(t, north, east, rudder)
    waypoints = [(100.0, 0.0, 0.0), (100.0, 100.0, 0.0), (0.0, 100.0, 0.0)]
    assert missions.arrivals(flight, waypoints) == [95.0, 195.0, 295.0]
    corners = missions.corner_metrics(flight, waypoints)
    assert [c["rudder_at_limit_s"] for c in corners] == [97.0, 100.0]


def test_the_arrival_row_itself_can_be_the_overshoot():
    """A coarse log: the row that arrives at corner (100, 0) is already 3 m past it (103, 0),
    outside the corner, 3 m from the outgoing leg; the overshoot is those 3 m."""
    flight = _flight([0.0, 1.0, 2.0, 3.0], [0.0, 103.0, 100.0, 100.0], [0.0, 0.0, 50.0, 100.0])
    waypoints = [(100.0, 0.0, 0.0), (100.0, 100.0, 0.0)]
    assert missions.arrivals(flight, waypoints) == [1.0, 3.0]
    assert missions.corner_metrics(flight, waypoints)[0]["overshoot_m"] == 3.0
