"""Soak (issue 30, item 5): the ground-station vehicle (``compose_vehicle``, as ``auvsim
vehicle`` builds it) as fast as it steps, a pymavlink ground station on loopback, a mission
looping with DO_JUMP, for ``AUVSIM_SOAK_S`` simulated seconds (default :data:`CI_SOAK_S`;
``AUVSIM_SOAK_S=7200`` is the two-hour soak of the issue, docs/faults.md §4 gives its cost).

Checked:

- every frame is counted, both ways: the link carries a seeded loss (1 % out, 5 % in) and
  1 % duplication each way, so what the vehicle sent (its impairment's units) equals what
  the ground station received plus the counted losses minus the counted duplicates, and
  what the ground station sent equals what the vehicle's impairment took in; every frame
  that got through decoded (no bad frames) and nothing else was lost (no uncounted loss:
  the equalities are exact);
- memory stays flat: the process's resident memory less what grows by design (the record's
  array, a row per control step, and the disturbance streams' history: :func:`_by_design_bytes`)
  grows by less than :data:`MEMORY_BOUND_MB` from the end of the first tenth of the run to
  its end (see the constant for why that bound);
- the mission loops: every lap's waypoints reached in order, the DO_JUMP taken each lap.
"""

from __future__ import annotations

import ctypes
import gc
import math
import os
import sys
import threading
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as M

from auvsim.runs.compose import compose_vehicle
from telemetry.gcs.mission import MissionItem, item_from_ned_m
from telemetry.mavlink.impairment import parse_impairment
from tests.fresh_process import in_fresh_process
from tests.runs.test_vehicle import Gcs

#: The soak's length in CI [s of simulated time]; the two-hour one by the environment.
CI_SOAK_S = 1800.0
SOAK_S = float(os.environ.get("AUVSIM_SOAK_S", CI_SOAK_S))
IMPAIRMENT = "loss=0.01,duplicate=0.01,in.loss=0.05,seed=11"
#: A square of 120 m legs at 10 m (a lap of 480 m: about 4.6 min at 2 m/s), then DO_JUMP back
#: to item 0 MAX_JUMP_REPEAT (100) times: more laps than two hours can fly.
LAP = [(120.0, 0.0, 10.0), (120.0, 120.0, 10.0), (0.0, 120.0, 10.0), (0.0, 0.0, 10.0)]
JUMP_REPEAT = 100
#: Growth allowed of the memory that is neither the record nor the noise history
#: (:func:`_by_design_bytes`) from the end of the first tenth to the end [MB]. Measured over
#: the two hours: 3.0 MB (184.1 MB at 864 s, 187.1 MB at 7057 s, about 0.5 kB per second of
#: simulated time, in steps of 0.1-0.6 MB; not found by tracemalloc in a run without the
#: ground station, whose only growth is the record and the noise). The half hour of CI, each
#: reading after a collection and an allocator trim (:func:`_rss_bytes`): 2.8 MB in each of
#: four runs (2026-12-22; without the trim 0.9-4.4 MB, so the bound was flaky). A leak of
#: one small object per frame (17 000 frames in 2 h
#: both ways, 200 bytes each: 3.4 MB on top) or of a boxed float per control step (72 000
#: steps, 32 bytes: 2.3 MB on top) would exceed it over the two hours; the CI length only
#: catches leaks ten times bigger.
MEMORY_BOUND_MB = 4.0
#: The ground station's heartbeat period [s, wall clock]: often enough that its frames
#: meet the impairment's losses in every soak length.
BEAT_S = 0.05
WALL_LIMIT_S = 1800.0  # the soak's own bound (a stalled vehicle fails, never hangs)
FLOAT_BYTES = sys.getsizeof(1.0)


#: glibc's malloc_trim, where there is one: what the allocator holds freed is handed back
#: before each reading, so the reading is what is live (freed arenas made it jump by up to
#: 4.4 MB between half-hour runs of the same code).
_MALLOC_TRIM = getattr(ctypes.CDLL(None), "malloc_trim", None)


def _rss_bytes() -> int:
    """Resident memory [bytes] after a full collection and a trim of the allocator."""
    gc.collect()
    if _MALLOC_TRIM is not None:
        _MALLOC_TRIM(0)
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def _by_design_bytes(composition) -> int:
    """What grows by design with the simulated time [bytes]: the record's array (grown by
    doubling, all of it resident: the copy touches the new half too) and the history of
    the world's held disturbance streams (:class:`auvsim.physics.noise.HeldNoise` keeps
    every sample it drew, as an array and as Python floats: some 40 bytes per sample, a
    sample per 0.1 s per stream)."""
    total = composition.core._episode.buffer._rows.nbytes
    for noise in (composition.world._w1, composition.world._w2):
        if noise is not None:
            floats = noise._floats
            total += noise._values.nbytes + sys.getsizeof(floats) + len(floats) * FLOAT_BYTES
    return total


class GroundStation:
    """A pymavlink ground station in a thread: a heartbeat each :data:`BEAT_S`, every
    frame read and counted, until :meth:`stop_sending`; then it only reads."""

    def __init__(self, port: int):
        self.gcs = Gcs(port)
        self.received = self.bad = 0
        self.gcs.conn.message_hooks.append(self._count)
        self.sending = True
        self.done = threading.Event()
        self.error = None
        self.lock = threading.Lock()
        self.thread = threading.Thread(target=self._loop, daemon=True)

    def start(self):
        self.thread.start()

    def _loop(self):
        last_beat = 0.0
        try:
            while not self.done.is_set():
                with self.lock:
                    if self.sending and time.monotonic() - last_beat >= BEAT_S:
                        self.gcs.heartbeat()
                        last_beat = time.monotonic()
                    msg = self.gcs.conn.recv_msg()
                if msg is None:
                    time.sleep(0.002)
        except BaseException as exc:  # surfaced by the test
            self.error = exc

    @property
    def sent(self) -> int:
        return self.gcs.mav.total_packets_sent

    def _count(self, conn, msg) -> None:
        """Every frame read, whoever read it (a pymavlink message hook)."""
        if msg.get_type() == "BAD_DATA":
            self.bad += 1
        else:
            self.received += 1

    def upload(self, items, timeout_s=60.0) -> int | None:
        """The mission protocol with re-sends (the link loses 1 %): MISSION_COUNT again after
        a second without a request; the final MISSION_ACK's type."""
        deadline = time.monotonic() + timeout_s
        with self.lock:
            self.gcs.mav.mission_count_send(1, 1, len(items))
        asked = time.monotonic()
        while time.monotonic() < deadline:
            with self.lock:
                msg = self.gcs.conn.recv_match(type=["MISSION_REQUEST_INT", "MISSION_ACK"])
            if msg is None:
                if time.monotonic() - asked > 1.0:
                    with self.lock:
                        self.gcs.mav.mission_count_send(1, 1, len(items))
                    asked = time.monotonic()
                time.sleep(0.005)
                continue
            if msg.get_type() == "MISSION_ACK":
                return msg.type
            with self.lock:
                self.gcs.mav.send(items[msg.seq].to_item_int(1, 1))
            asked = time.monotonic()
        return None

    def command(self, command, *params, timeout_s=30.0) -> int | None:
        """COMMAND_LONG, re-sent each second until its COMMAND_ACK comes."""
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                self.gcs.mav.command_long_send(1, 1, command, 0, *p)
            until = time.monotonic() + 1.0
            while time.monotonic() < until:
                with self.lock:
                    msg = self.gcs.conn.recv_match(type="COMMAND_ACK")
                if msg is None:
                    time.sleep(0.005)
                    continue
                if msg.command == command:
                    return msg.result
        return None


def _lap_items(origin):
    items = [item_from_ned_m(k, p, origin) for k, p in enumerate(LAP)]
    jump = MissionItem(len(LAP), M.MAV_FRAME_MISSION, M.MAV_CMD_DO_JUMP, 0.0, 0.0, 0.0,
                       (0.0, float(JUMP_REPEAT), 0.0, 0.0))  # fmt: skip
    return [*items, jump]


@pytest.mark.slow
def test_soak_max_speed_with_a_ground_station_and_a_looping_mission(request):
    if not in_fresh_process(request):  # its memory is its own process's
        return
    composition = compose_vehicle(
        "steering", depth_m=10.0, gcs_url="udpin:127.0.0.1:0", speed_factor=math.inf,
        duration_s=SOAK_S, endpoint_options={"impairment": parse_impairment(IMPAIRMENT)},
    )  # fmt: skip
    vehicle = composition.source
    endpoint = vehicle.endpoint
    ground = GroundStation(endpoint.port)
    samples: list[tuple[float, int]] = []  # (t [s], bytes not the record's)
    buffer = {}
    started = time.monotonic()
    state = {"t_s": 0.0, "stopped_sending": False}

    def observe(t_s, row):
        state["t_s"] = t_s
        if not samples or t_s >= samples[-1][0] + SOAK_S / 50:
            buffer["bytes"] = _by_design_bytes(composition)
            samples.append((t_s, _rss_bytes() - buffer["bytes"]))
        assert time.monotonic() - started < WALL_LIMIT_S, f"soak stalled at {t_s:.0f} s"

    box = {}

    def fly():
        try:
            box["record"] = composition.run(observers=[observe], resume=True)
        except BaseException as exc:  # surfaced below
            box["error"] = exc

    # the mission goes up before the vehicle flies: the protocol answered by a serving loop
    # is what the soak exercises, so fly first, upload and start through the link
    thread = threading.Thread(target=fly, daemon=True)
    thread.start()
    try:
        ack = ground.upload(_lap_items(vehicle.origin))
        assert ack == M.MAV_MISSION_ACCEPTED, f"upload: {ack}"
        result = ground.command(M.MAV_CMD_MISSION_START, 0, 0)
        assert result == M.MAV_RESULT_ACCEPTED, f"MISSION_START: {result}"
        ground.start()
        while thread.is_alive() and state["t_s"] < SOAK_S - 30.0:
            time.sleep(0.05)
            assert time.monotonic() - started < WALL_LIMIT_S
        with ground.lock:
            ground.sending = False  # the last 30 s: nothing in flight towards the vehicle
        thread.join(WALL_LIMIT_S)
        time.sleep(0.5)  # what the vehicle sent last reaches the ground station
    finally:
        ground.done.set()
        if ground.thread.is_alive():
            ground.thread.join(10.0)
        endpoint.close()
    assert "error" not in box, box.get("error")
    assert ground.error is None, ground.error
    wall_s = time.monotonic() - started
    record = box["record"]
    link = record.metadata["link"]
    out, inc = link["impairment"]["out"], link["impairment"]["in"]
    print(f"soak {SOAK_S:.0f} s simulated in {wall_s:.1f} s wall; link {link}; "
          f"ground station sent {ground.sent}, received {ground.received}")  # fmt: skip
    # every frame counted: exact equalities, no slack
    assert ground.bad == 0 and link["bad_frames"] == 0
    assert out["lost"] > 0 and inc["lost"] > 0 and out["duplicated"] > 0
    assert ground.received == out["units"] - out["lost"] + out["duplicated"] == out["delivered"]
    assert inc["units"] == ground.sent
    assert (
        link["frames_received"]
        == inc["delivered"]
        == inc["units"] - inc["lost"] + inc["duplicated"]
    )
    # memory: flat after the first tenth
    t = np.array([s[0] for s in samples])
    other = np.array([s[1] for s in samples], dtype=float) / 1e6
    settled = other[t >= 0.1 * SOAK_S]
    growth_mb = float(settled.max() - settled[0])
    print(f"memory besides the record and the noise history: {other[0]:.1f} MB at start, "
          f"{settled[0]:.1f} MB at {0.1 * SOAK_S:.0f} s, max {settled.max():.1f}, end "
          f"{other[-1]:.1f} MB; those {buffer['bytes'] / 1e6:.1f} MB")  # fmt: skip
    print(
        "memory besides the record and the noise history [MB] by time [s]:",
        " ".join(f"{a:.0f}:{b:.1f}" for a, b in zip(t, other, strict=True)),
    )
    assert growth_mb < MEMORY_BOUND_MB
    # the mission looped: the lap's waypoints in order, the jump taken each lap
    reached = [e["seq"] for e in record.metadata["events"] if e["event"] == "reached"]
    laps = len(reached) // (len(LAP) + 1)
    # a lap of 480 m at 2 m/s with its four turns: about 277 s (26 laps in 2 h, measured),
    # counted from the mission's start (the vehicle steps unpaced while the ground station
    # uploads, so under load the start comes later in simulated time)
    events = record.metadata["events"]
    start_s = next(e["t_s"] for e in events if e["event"] == "mission start")
    assert laps >= max(1, int((SOAK_S - start_s) / 320.0) - 1), (start_s, reached)
    assert reached[: laps * (len(LAP) + 1)] == list(range(len(LAP) + 1)) * laps
    assert record.metadata["stopped"] == "duration"
    assert float(record["t_s"][-1]) >= SOAK_S - 0.1
