"""Rerun sink: .rrd round trip against the run record, geom shapes, frames,
unreachable viewers, loopback serving, a real browser, and a printed overhead benchmark.

Independent references used here: Fossen's ZYX rotation matrix (eq. 2.18, written out
again below, not imported), the analytic box / polygonal-prism volumes, and the model's
own numbers (model/infante.xml) for the geom list.
"""

from __future__ import annotations

import base64
import colorsys
import fcntl
import io
import json
import math
import os
import shutil
import subprocess
import time
import warnings

import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from telemetry.attitude import attitude
from telemetry.mavlink.transport import free_port
from telemetry.record import RecordBuffer, RunRecord
from telemetry.rerun import geometry
from telemetry.rerun import sink as rs
from telemetry.rerun import viewer as rerun_viewer
from tests.oracles import fossen_rotation, quat_xyzw_to_matrix

STATE_CHANNELS = [
    "north_m", "east_m", "down_m", "roll_rad", "pitch_rad", "yaw_rad",
    "u_m_s", "v_m_s", "w_m_s", "p_rad_s", "q_rad_s", "r_rad_s",
    "rudder_rad", "stern_rad", "thrust_n", "yaw_desired_rad",
]  # fmt: skip
HULL_RGB = (0.95, 0.72, 0.10)  # model/infante.xml, default class "hull"


# ============================================================================ helpers
def read_rrd(path):
    """Entity -> {"static": {component: value}, "times_s": array, component: list}."""
    out: dict[str, dict] = {}
    for chunk in RrdReader(path).stream():
        entity = chunk.entity_path
        entry = out.setdefault(entity, {"static": {}, "rows": []})
        batch = chunk.to_record_batch()
        if rs.TIMELINE in batch.schema.names:  # durations as int ns, then seconds
            i = batch.schema.get_field_index(rs.TIMELINE)
            batch = batch.set_column(i, rs.TIMELINE, batch.column(i).cast("int64"))
        batch = batch.to_pydict()
        if chunk.is_static:
            for key, values in batch.items():
                if not key.startswith("rerun.controls"):
                    entry["static"][key] = values[-1]
            continue
        assert chunk.timeline_names == [rs.TIMELINE], (entity, chunk.timeline_names)
        times = batch[rs.TIMELINE]
        for i, t in enumerate(times):
            row = {k: v[i] for k, v in batch.items() if not k.startswith("rerun.controls")}
            row[rs.TIMELINE] = t * 1e-9
            entry["rows"].append(row)
    for entry in out.values():
        entry["rows"].sort(key=lambda r: r[rs.TIMELINE])
    return out


def times_of(entry):
    return np.array([r[rs.TIMELINE] for r in entry["rows"]])


def column(entry, component):
    return [r[component] for r in entry["rows"]]


def scalars_of(entry):
    return np.array([v[0] for v in column(entry, "Scalars:scalars")])


def synthetic_record(n=120, dt=0.1, extra=True) -> RunRecord:
    """A path-following-like record with every known channel plus unknown ones."""
    t = np.arange(n) * dt
    rng = np.random.default_rng(6)
    ch = {"t_s": t}
    ch["north_m"] = 2.0 * t
    ch["east_m"] = 5.0 * np.sin(0.1 * t)
    ch["down_m"] = 0.3 * t
    ch["roll_rad"] = 0.05 * np.sin(t)
    ch["pitch_rad"] = -0.1 * np.cos(0.5 * t)
    ch["yaw_rad"] = np.arctan2(0.5 * np.cos(0.1 * t), 2.0)
    ch["yaw_desired_rad"] = np.full(n, 0.2)
    for name in ["u_m_s", "v_m_s", "w_m_s", "p_rad_s", "q_rad_s", "r_rad_s"]:
        ch[name] = rng.normal(size=n)
    ch["rudder_rad"] = 0.4 * np.sin(0.3 * t)
    ch["stern_rad"] = -0.2 * np.sin(0.2 * t)
    ch["thrust_n"] = np.full(n, 400.0)
    if extra:
        ch["path_x_m"] = 2.0 * t + 1.0
        ch["path_y_m"] = 5.0 * np.sin(0.1 * t) + 0.5
        ch["path_z_m"] = 0.3 * t
        ch["target_north_m"] = ch["path_x_m"] + 0.2
        ch["target_east_m"] = ch["path_y_m"] - 0.1
        ch["target_down_m"] = ch["path_z_m"]
        ch["w1_n"] = rng.normal(size=n)
        ch["w2_rad"] = 1e-3 * rng.normal(size=n)
        ch["attenuation_ratio"] = np.linspace(0.0, 0.3, n)
        ch["battery_v"] = np.linspace(48, 47, n)  # unknown channel -> plots/other
    return RunRecord(ch, {"scenario": "synthetic"})


@pytest.fixture(scope="module")
def infante_geoms():
    from auvsim.physics.vehicle import load_vehicle
    from auvsim.physics.visual_geometry import body_geoms

    return body_geoms(load_vehicle().model)


# ============================================================================ shapes
def _component(archetype, name):
    return getattr(archetype, name).as_arrow_array().to_pylist()


def test_geom_shapes_carry_mujoco_sizes():
    # MuJoCo sizes: ellipsoid semi-axes, box half extents, cylinder (radius, half length)
    ellipsoid = geometry.geom_shape(
        {"type": "ellipsoid", "size": (2.25, 0.55, 0.3), "rgba": (1, 0, 0, 1)}
    )
    assert isinstance(ellipsoid, rr.Ellipsoids3D)
    np.testing.assert_allclose(_component(ellipsoid, "half_sizes"), [[2.25, 0.55, 0.3]])
    sphere = geometry.geom_shape({"type": "sphere", "size": (0.4,)})
    np.testing.assert_allclose(_component(sphere, "half_sizes"), [[0.4, 0.4, 0.4]])
    box = geometry.geom_shape({"type": "box", "size": (0.18, 0.015, 0.25)})
    assert isinstance(box, rr.Boxes3D)
    np.testing.assert_allclose(_component(box, "half_sizes"), [[0.18, 0.015, 0.25]])
    cylinder = geometry.geom_shape({"type": "cylinder", "size": (0.09, 0.12)})
    assert isinstance(cylinder, rr.Cylinders3D)
    np.testing.assert_allclose(_component(cylinder, "lengths"), [0.24])
    np.testing.assert_allclose(_component(cylinder, "radii"), [0.09])


def test_geom_shape_bad_input_names_the_field():
    with pytest.raises(ValueError, match=r"'hull': ellipsoid size = \[1.0, -1.0, 1.0\]"):
        geometry.geom_shape({"name": "hull", "type": "ellipsoid", "size": (1.0, -1.0, 1.0)})
    with pytest.raises(ValueError, match="type = 'capsule'"):
        geometry.geom_shape({"name": "x", "type": "capsule", "size": (1, 1, 0)})


# ============================================================================ geoms
def test_visual_geometry_reads_the_infante_geoms(infante_geoms):
    by_name = {g["name"]: g for g in infante_geoms}
    assert set(by_name) == {
        "hull", "rudder_port", "rudder_starboard", "stern_plane_port",
        "stern_plane_starboard", "thruster_port", "thruster_starboard",
    }  # fmt: skip
    hull = by_name["hull"]
    assert hull["type"] == "ellipsoid" and hull["fin"] is None
    np.testing.assert_allclose(hull["size"], (2.25, 0.55, 0.37641967))  # model/README.md §8
    np.testing.assert_allclose(hull["pos"], (0.0, 0.0, -0.05))  # on the centre of buoyancy
    np.testing.assert_allclose(hull["rgba"], (*HULL_RGB, 1.0), atol=1e-6)
    assert by_name["rudder_port"]["fin"] == "rudder"
    assert by_name["stern_plane_starboard"]["fin"] == "stern_plane"
    np.testing.assert_allclose(by_name["stern_plane_port"]["pos"], (-2.05, -0.65, 0.0))
    # The thruster cylinder is turned (euler 0 pi/2 0) so its axis is body x.
    thr = by_name["thruster_port"]
    assert thr["type"] == "cylinder"
    rot = quat_xyzw_to_matrix(np.roll(np.asarray(thr["quat"], dtype=float), -1))
    radius, half_length = thr["size"][:2]
    assert (radius, half_length) == pytest.approx((0.09, 0.12))
    np.testing.assert_allclose(np.abs(rot @ [0.0, 0.0, 1.0]), [1.0, 0.0, 0.0], atol=1e-6)


# ============================================================================ frames
@pytest.mark.parametrize("euler", [(0.0, 0.0, 0.0), (0.3, -0.2, 2.5), (-1.0, 1.2, -3.0)])
def test_row_attitude_is_fossen_rotation(euler):
    row = dict(zip(("roll_rad", "pitch_rad", "yaw_rad"), euler, strict=True))
    q = attitude(row).as_quat()  # scalar last, as rerun takes it
    np.testing.assert_allclose(quat_xyzw_to_matrix(q), fossen_rotation(*euler), atol=1e-12)


def test_fin_hinge_signs_follow_the_model():
    """model/infante.xml: positive rudder -> positive sway force (trailing edge to port,
    -y); positive stern plane -> downward force at the stern (trailing edge up, -z)."""
    trailing_edge = np.array([-0.18, 0.0, 0.0])  # fin geom frame, half chord aft
    rudder = quat_xyzw_to_matrix(geometry.fin_orientation_xyzw("rudder", (1, 0, 0, 0), 0.3))
    stern = quat_xyzw_to_matrix(geometry.fin_orientation_xyzw("stern_plane", (1, 0, 0, 0), 0.3))
    np.testing.assert_allclose(rudder @ trailing_edge, [-0.18 * math.cos(0.3),
                                                        -0.18 * math.sin(0.3), 0.0])  # fmt: skip
    np.testing.assert_allclose(stern @ trailing_edge, [-0.18 * math.cos(0.3), 0.0,
                                                       -0.18 * math.sin(0.3)])  # fmt: skip


# ============================================================================ round trip
def test_channel_entities_are_distinct_and_cover_the_groups():
    rec = synthetic_record()
    paths = [rs.channel_entity(n) for n in rec.names if n != "t_s"]
    assert len(set(paths)) == len(paths)
    assert rs.channel_entity("yaw_desired_rad") == "plots/yaw_rad/desired"
    assert rs.channel_entity("battery_v") == "plots/other/battery_v"
    assert rs.channel_entity("cross_track_error_m") == "plots/path_error_m/cross_track_error_m"


def check_rrd_matches_record(path, record, geoms):
    data = read_rrd(path)
    t = record["t_s"]
    n = len(record)
    for name in record.names:
        if name == "t_s":
            continue
        entry = data["/" + rs.channel_entity(name)]
        assert len(entry["rows"]) == n, name
        np.testing.assert_allclose(times_of(entry), t, atol=1e-9, rtol=0, err_msg=name)
        np.testing.assert_array_equal(scalars_of(entry), record[name], err_msg=name)
        assert entry["static"]["SeriesLines:names"] == [name]
    # 3-D: the world frame, the vehicle pose, the trail.
    assert data["/world"]["static"]["ViewCoordinates:xyz"] == [[3, 6, 2]]  # RIGHT_HAND_Z_DOWN
    pos = np.column_stack([record[c] for c in ("north_m", "east_m", "down_m")])
    vehicle = data["/world/vehicle"]
    assert len(vehicle["rows"]) == n
    np.testing.assert_array_equal(
        np.array([r[0] for r in column(vehicle, "Transform3D:translation")]),
        pos.astype(np.float32),
    )
    quats = np.array([r[0] for r in column(vehicle, "Transform3D:quaternion")])
    for k in (0, n // 2, n - 1):
        euler = [record[c][k] for c in ("roll_rad", "pitch_rad", "yaw_rad")]
        np.testing.assert_allclose(quat_xyzw_to_matrix(quats[k]), fossen_rotation(*euler),
                                   atol=1e-6)  # fmt: skip
    trail = np.array([r[0] for r in column(data["/world/trail"], "LineStrips3D:strips")])
    assert trail.shape == (n, 2, 3)
    np.testing.assert_array_equal(trail[1:, 0], pos[:-1].astype(np.float32))
    np.testing.assert_array_equal(trail[:, 1], pos.astype(np.float32))
    # The hull, fins and thrusters as rerun shapes of the MuJoCo sizes.
    shape_keys = {"ellipsoid": "Ellipsoids3D:half_sizes", "box": "Boxes3D:half_sizes",
                  "cylinder": "Cylinders3D:radii"}  # fmt: skip
    for geom in geoms:
        entry = data[f"/world/vehicle/{geom['name']}"]
        stored = np.array(entry["static"][shape_keys[geom["type"]]]).reshape(-1)
        expected = geom["size"][:1] if geom["type"] == "cylinder" else geom["size"][:3]
        np.testing.assert_allclose(stored, expected, rtol=1e-6)
        if geom["fin"] is None:
            assert not entry["rows"]
            continue
        assert len(entry["rows"]) == n
        angle = record[rs.FIN_CHANNELS[geom["fin"]]]
        quats = np.array([r[0] for r in column(entry, "Transform3D:quaternion")])
        expected = geometry.fin_orientation_xyzw(geom["fin"], geom["quat"], angle)
        np.testing.assert_allclose(quats, expected, atol=1e-7)
    return data


def test_rrd_round_trip_of_a_synthetic_record(tmp_path, infante_geoms):
    record = synthetic_record()
    path = tmp_path / "synthetic.rrd"
    with rs.RerunSink("save", path, geoms=infante_geoms, recording_id="synthetic") as sink:
        sink.log_record(record)
    reader = RrdReader(path)
    assert [s.recording_id for s in reader.recordings()] == ["synthetic"]
    assert len(reader.blueprints()) == 1, "the default blueprint is stored in the file"
    data = check_rrd_matches_record(path, record, infante_geoms)
    hull = data["/world/vehicle/hull"]["static"]
    assert hull["Ellipsoids3D:colors"] == [rr.components.Color(
        [round(255 * c) for c in (*HULL_RGB, 1.0)]).as_arrow_array().to_pylist()[0]]  # fmt: skip
    # Path following: desired path (static, from path_*), moving target, derived errors.
    path_pts = np.column_stack([record[c] for c in rs.PATH])
    strip = data["/world/desired_path"]["static"]["LineStrips3D:strips"][0]
    np.testing.assert_array_equal(np.array(strip), path_pts.astype(np.float32))
    target = data["/world/target"]
    assert len(target["rows"]) == len(record)
    np.testing.assert_array_equal(
        np.array([r[0] for r in column(target, "Transform3D:translation")]),
        np.column_stack([record[c] for c in rs.TARGET]).astype(np.float32),
    )
    err = data["/plots/path_error_m/east"]
    np.testing.assert_allclose(scalars_of(err), record["east_m"] - record["target_east_m"])


def test_rrd_round_trip_of_a_simulator_run(tmp_path, infante_geoms):
    from auvsim.physics.simulator import Simulator

    sim = Simulator()
    sim.reset(nu=(2, 0, 0, 0, 0, 0), thrust_n=400)
    sim.set_command(0.1, 0, 400)
    recorder = RecordBuffer(STATE_CHANNELS)

    def append(s):
        recorder.append(
            s.time_s, [*s.position_ned_m, *s.euler_rad, *s.nu, s.rudder_rad, s.stern_rad,
                       s.thrust_n, 0.0],
        )  # fmt: skip

    append(sim.state())
    for _ in range(40):
        sim.step()
        append(sim.state())
    record = recorder.to_record({"scenario": "turn"})
    path = tmp_path / "sim.rrd"
    with rs.RerunSink("save", path, geoms=infante_geoms) as sink:
        sink.log_record(record)
    check_rrd_matches_record(path, record, infante_geoms)
    assert record["rudder_rad"][-1] > 0.09  # the servo reached the 0.1 rad command


@pytest.mark.parametrize("batch_s", [0.0, 0.2, 60.0])  # a batch per row, some, one at close
def test_live_sink_logs_at_the_configured_sim_rate(tmp_path, infante_geoms, batch_s):
    record = synthetic_record(n=201, dt=0.01)  # 2 s at 100 Hz
    path = tmp_path / "live.rrd"
    with rs.RerunSink(
        "save", path, geoms=infante_geoms, rate_hz=10.0, live_batch_s=batch_s
    ) as sink:
        logged = [
            sink.log_row(t, {n: record[n][k] for n in record.names if n != "t_s"})
            for k, t in enumerate(record["t_s"])
        ]
    kept = np.flatnonzero(logged)
    np.testing.assert_array_equal(kept, np.arange(0, 201, 10))  # 10 rows per sim second
    data = read_rrd(path)
    for name in ("yaw_rad", "rudder_rad", "w1_n", "battery_v"):
        entry = data["/" + rs.channel_entity(name)]
        np.testing.assert_allclose(times_of(entry), record["t_s"][kept], atol=1e-9)
        np.testing.assert_array_equal(scalars_of(entry), record[name][kept])
    pos = np.column_stack([record[c] for c in rs.POSITION])[kept].astype(np.float32)
    trail = np.array([r[0] for r in column(data["/world/trail"], "LineStrips3D:strips")])
    np.testing.assert_array_equal(trail[1:, 0], pos[:-1])
    np.testing.assert_array_equal(trail[:, 1], pos)
    # the desired path is traced live, continuous across batches
    path_pts = np.column_stack([record[c] for c in rs.PATH])[kept].astype(np.float32)
    trace = data["/world/desired_path_trace"]
    segs = np.array([r[0] for r in column(trace, "LineStrips3D:strips")])
    np.testing.assert_array_equal(segs[1:, 0], path_pts[:-1])
    np.testing.assert_array_equal(segs[:, 1], path_pts)
    fin = data["/world/vehicle/rudder_port"]
    assert len(fin["rows"]) == len(kept)
    assert len(RrdReader(path).blueprints()) == 1


def test_bad_input_raises_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="mode"):
        rs.RerunSink("stream", tmp_path / "x.rrd")
    with pytest.raises(ValueError, match="rate_hz"):
        rs.RerunSink("save", tmp_path / "x.rrd", rate_hz=0)
    with pytest.raises(ValueError, match="connect URL"):
        rs.RerunSink("connect", "ftp://127.0.0.1:1")
    sink = rs.RerunSink("save", tmp_path / "y.rrd")
    with pytest.raises(ValueError, match="differ in length"):
        sink.log_record({"t_s": [0.0, 1.0], "yaw_rad": [0.0]})
    with pytest.raises(ValueError, match="desired_path_ned_m"):
        sink.log_desired_path([[0, 0, 0]])
    sink.close()


# ============================================================================ unreachable
def _rerun_warnings(caught):
    return [w for w in caught if issubclass(w.category, rs.RerunUnavailableWarning)]


def test_connect_refused_gives_one_warning_and_the_run_continues(tmp_path):
    port = free_port()  # nothing listens there
    record = synthetic_record(n=20)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sink = rs.RerunSink("connect", rerun_viewer.grpc_url("127.0.0.1", port))
        sink.log_record(record)
        for k in range(5):
            sink.log_row(float(k), {"yaw_rad": 0.0})
        sink.close()
    assert len(_rerun_warnings(caught)) == 1, [str(w.message) for w in caught]
    assert "127.0.0.1" in str(_rerun_warnings(caught)[0].message)
    assert not sink.enabled and sink.rows_logged == 0
    saved = record.save(tmp_path / "run.npz")  # the record itself is still saved
    assert len(RunRecord.load(saved)) == 20


def test_spawn_without_display_gives_one_warning(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sink = rs.RerunSink("spawn", grpc_port=0)
        sink.log_record(synthetic_record(n=10))
        sink.close()
    assert len(_rerun_warnings(caught)) == 1
    assert not sink.enabled


@pytest.mark.skipif(rerun_viewer.find_rerun_executable() is None, reason="no rerun executable")
def test_spawn_whose_viewer_dies_gives_one_warning(monkeypatch):
    """A display that does not exist: the viewer process starts, then exits."""
    monkeypatch.setenv("DISPLAY", ":97")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sink = rs.RerunSink("spawn", grpc_port=0, connect_timeout_s=10)
        sink.log_record(synthetic_record(n=10))
        sink.close()
    messages = [str(w.message) for w in _rerun_warnings(caught)]
    assert len(messages) == 1 and "exited with status" in messages[0], messages
    assert not sink.enabled


@pytest.mark.skipif(rerun_viewer.find_rerun_executable() is None, reason="no rerun executable")
def test_serve_on_a_busy_port_gives_one_warning_at_the_caller():
    import socket

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            sink = rs.RerunSink("serve", grpc_port=port, web_port=free_port())
            sink.log_row(0.0, {"yaw_rad": 0.0})
            sink.close()
    found = _rerun_warnings(caught)
    assert len(found) == 1 and "exited with status" in str(found[0].message)
    assert found[0].filename == __file__  # attributed to the caller, not the sink
    assert not sink.enabled


def _listening_addresses(port: int) -> set[str]:
    """Local addresses listening on ``port`` (from /proc/net/tcp{,6})."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(table):
            continue
        with open(table) as f:
            for line in f.readlines()[1:]:
                local, state = line.split()[1], line.split()[3]
                addr, p = local.split(":")
                if int(p, 16) == port and state == "0A":  # LISTEN
                    found.add(addr)
    return found


@pytest.mark.skipif(rerun_viewer.find_rerun_executable() is None, reason="no rerun executable")
def test_serve_binds_loopback_only(infante_geoms):
    grpc_port, web_port = free_port(), free_port()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sink = rs.RerunSink("serve", geoms=infante_geoms, grpc_port=grpc_port, web_port=web_port)
    assert not _rerun_warnings(caught), [str(w.message) for w in caught]
    try:
        assert sink.enabled and sink.server.alive()
        for port in (grpc_port, web_port):
            assert _listening_addresses(port) == {"0100007F"}, port  # 127.0.0.1 only
        assert sink.viewer_url.startswith(f"http://127.0.0.1:{web_port}/?url=rerun%2Bhttp")
        sink.log_record(synthetic_record(n=30))
        sink.flush()
        assert sink.enabled
    finally:
        sink.close()
    assert not sink.server.alive()


# ============================================================================ browser
class _DevToolsPipe:
    """Minimal Chrome DevTools protocol client over --remote-debugging-pipe (fds 3, 4)."""

    def __init__(self, chromium: str, args: list[str], stderr):
        to_child_r, self._to_child_w = os.pipe()
        self._from_child_r, from_child_w = os.pipe()
        high = [fcntl.fcntl(fd, fcntl.F_DUPFD, 10) for fd in (to_child_r, from_child_w)]
        os.close(to_child_r)
        os.close(from_child_w)

        def to_fds_3_and_4():
            os.dup2(high[0], 3)
            os.dup2(high[1], 4)

        self.process = subprocess.Popen(
            [chromium, "--remote-debugging-pipe", *args],
            pass_fds=(3, 4),
            preexec_fn=to_fds_3_and_4,  # noqa: PLW1509 - single-threaded test helper
            stdout=subprocess.DEVNULL,
            stderr=stderr,
        )
        for fd in high:
            os.close(fd)
        self._buffer = b""
        self._id = 0

    def call(self, method, params=None, session=None):
        self._id += 1
        message = {"id": self._id, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = session
        os.write(self._to_child_w, json.dumps(message).encode() + b"\0")
        while True:
            while b"\0" not in self._buffer:
                chunk = os.read(self._from_child_r, 1 << 20)
                if not chunk:
                    raise RuntimeError("chromium closed the DevTools pipe")
                self._buffer += chunk
            raw, self._buffer = self._buffer.split(b"\0", 1)
            reply = json.loads(raw)
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply["result"]

    def close(self):
        self.process.terminate()
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait(timeout=10)
        os.close(self._to_child_w)
        os.close(self._from_child_r)


def hull_colour_pixels(rgb: np.ndarray) -> int:
    """Pixels whose hue and saturation are those of the hull colour (any shading)."""
    hue0, sat0, _ = colorsys.rgb_to_hsv(*HULL_RGB)  # 0.122 (44 deg), 0.89
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    mx, mn = rgb.max(-1), rgb.min(-1)
    sat = np.where(mx > 0, (mx - mn) / np.maximum(mx, 1e-9), 0)
    delta = np.maximum(mx - mn, 1e-9)
    hue = np.where(mx == r, ((g - b) / delta) % 6, np.where(mx == g, (b - r) / delta + 2,
                                                           (r - g) / delta + 4)) / 6  # fmt: skip
    match = (np.abs(hue - hue0) < 0.035) & (sat > sat0 - 0.25) & (mx > 0.3)
    return int(match.sum())


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(
    CHROMIUM is None,
    reason="chromium is not installed (Debian: apt-get install chromium); the real-browser "
    "test of the rerun web viewer needs it",
)
@pytest.mark.skipif(rerun_viewer.find_rerun_executable() is None, reason="no rerun executable")
def test_web_viewer_in_headless_chromium_shows_the_hull(tmp_path, infante_geoms):
    import matplotlib.image

    record = synthetic_record(n=60, extra=False)
    rrd = tmp_path / "browser.rrd"
    with rs.RerunSink("save", rrd, geoms=infante_geoms) as sink:
        sink.log_record(record)
    server = rerun_viewer.serve_recording(rrd, grpc_port=free_port(), web_port=free_port())
    assert _listening_addresses(server.web_port) == {"0100007F"}
    stderr = open(tmp_path / "chromium.log", "wb")  # noqa: SIM115 - closed below
    browser = _DevToolsPipe(
        CHROMIUM,
        [
            "--headless=new", "--no-sandbox", "--no-first-run", "--disable-dev-shm-usage",
            f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1280,800",
            # WebGL on the CPU: ANGLE over SwiftShader.
            "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
            "--ignore-gpu-blocklist", "--enable-webgl", "about:blank",
        ],
        stderr,
    )  # fmt: skip
    shot = tmp_path / "web_viewer.png"
    try:
        target = browser.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = browser.call("Target.attachToTarget", {"targetId": target, "flatten": True})[
            "sessionId"
        ]
        browser.call("Page.enable", session=session)
        browser.call("Page.navigate", {"url": server.web_url + "&renderer=webgl"},
                     session=session)  # fmt: skip
        deadline = time.monotonic() + 90
        pixels = 0
        while time.monotonic() < deadline:
            time.sleep(3)
            png = base64.b64decode(
                browser.call("Page.captureScreenshot", {"format": "png"}, session=session)["data"]
            )
            shot.write_bytes(png)
            rgb = matplotlib.image.imread(io.BytesIO(png), format="png")[..., :3]
            h, w = rgb.shape[:2]
            view3d = rgb[int(0.06 * h) : int(0.8 * h), : int(0.55 * w)]  # left: the 3-D view
            pixels = hull_colour_pixels(view3d)
            if pixels > 500:
                break
    finally:
        browser.close()
        stderr.close()
        server.stop()
    assert shot.exists(), "no screenshot was taken"
    grey = rgb.mean(-1)
    assert grey.std() > 0.05 and len(np.unique((rgb * 255).astype(np.uint8).reshape(-1, 3),
                                               axis=0)) > 50, "screenshot is blank"  # fmt: skip
    assert pixels > 500, f"hull colour {HULL_RGB} not found in the 3-D view of {shot}"
    print(f"web viewer screenshot: {shot} ({pixels} hull-coloured pixels)")
