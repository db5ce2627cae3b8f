"""Link impairment in the one wire layer (issue 30, item 2): the seeded model against its
own draws (exact counts), the UDP transport and the ArduPilot JSON endpoint through it, and
what lockstep tolerates: with 5 % loss each way the JSON lockstep completes every frame
with no fail-safe step (a lost reply costs SITL one re-send); without answering re-sends it
stalls at the first lost reply. Loopback only, every wait bounded."""

from __future__ import annotations

import math
import socket
import struct
import threading
import time

import numpy as np
import pytest

from telemetry.autopilots.ardupilot_json import JsonSitlEndpoint
from telemetry.mavlink.impairment import (
    ImpairedQueue,
    Impairment,
    ImpairmentError,
    LinkImpairment,
    parse_impairment,
)
from telemetry.mavlink.transport import Transport, parse_url


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def _draws(seed, n):
    rng = np.random.default_rng(seed)
    return rng.random((n, 4))


# ------------------------------------------------------------------------------ model
def test_spec_text_sets_each_direction_and_names_a_bad_key():
    link = parse_impairment("loss=0.05,jitter_ms=50,out.latency_ms=200,in.reorder=0.1,seed=7")
    assert link.outgoing == Impairment(latency_s=0.2, jitter_s=0.05, loss=0.05)
    assert link.incoming == Impairment(jitter_s=0.05, loss=0.05, reorder=0.1)
    assert link.seed == 7 and link.active
    assert not parse_impairment("").active
    for text, message in (
        ("lost=0.1", "unknown key 'lost'"),
        ("up.loss=0.1", "unknown key 'up.loss'"),
        ("loss=1.0", "loss = 1.0: expected a probability in 0..1 .below 1"),
        ("loss=2", "expected a probability in 0..1"),
        ("latency_ms=-5", "latency_ms = -5.0: expected a delay >= 0 ms"),
        ("jitter_ms=abc", "'abc': not a number"),
        ("loss", "expected KEY=VALUE"),
        ("seed=x", "seed = 'x'"),
    ):
        with pytest.raises(ImpairmentError, match=message):
            parse_impairment(text)


def test_loss_and_duplication_are_exactly_the_seeded_draws():
    impairment = Impairment(loss=0.1, duplicate=0.2)
    clock = Clock()
    queue = ImpairedQueue(impairment, 11, clock)
    for k in range(1000):
        queue.push(k)
    out = queue.due()
    draws = _draws(11, 1000)
    lost = draws[:, 0] < 0.1
    twice = ~lost & (draws[:, 1] < 0.2)
    assert queue.counts == {"units": 1000, "lost": int(lost.sum()), "duplicated": int(twice.sum()),
                            "reordered": 0, "delivered": len(out)}  # fmt: skip
    expected = [k for k in range(1000) if not lost[k] for _ in range(2 if twice[k] else 1)]
    assert out == expected  # no delay: in order, each duplicate right after its original


def test_latency_and_jitter_delay_each_unit_by_its_draw():
    clock = Clock()
    queue = ImpairedQueue(Impairment(latency_s=0.2, jitter_s=0.05), 3, clock)
    for k in range(50):
        clock.t = 0.01 * k
        queue.push(k)
    draws = _draws(3, 50)
    due = {k: 0.01 * k + 0.2 + 0.05 * draws[k, 2] for k in range(50)}
    clock.t = 0.2
    assert queue.due() == [k for k in range(50) if due[k] <= 0.2]
    clock.t = 10.0
    rest = queue.due()
    assert rest == sorted(rest, key=lambda k: due[k])  # jitter reorders by due time
    assert sorted(rest) == [k for k in range(50) if due[k] > 0.2]


def test_reorder_holds_a_unit_behind_the_next_and_a_stream_keeps_its_order():
    clock = Clock()
    queue = ImpairedQueue(Impairment(reorder=0.3), 5, clock)
    for k in range(200):
        queue.push(k)
    held_at_end = queue._held is not None  # nothing came after it: it stays last
    queue.release()
    out = queue.due()
    assert sorted(out) == list(range(200)) and out != list(range(200))
    swaps = sum(1 for a, b in zip(out, out[1:], strict=False) if a > b)
    assert swaps == queue.counts["reordered"] - held_at_end > 0
    with pytest.raises(ImpairmentError, match="TCP neither loses nor reorders"):
        ImpairedQueue(Impairment(loss=0.1), 0, clock, in_order=True)
    stream = ImpairedQueue(Impairment(latency_s=0.1, jitter_s=0.5), 5, clock, in_order=True)
    for k in range(100):
        clock.t = 0.001 * k
        stream.push(k)
    clock.t = 100.0
    assert stream.due() == list(range(100))


def test_a_udp_transport_delivers_what_the_counts_say():
    link = LinkImpairment(outgoing=Impairment(latency_s=0.01, jitter_s=0.02, loss=0.1,
                                              duplicate=0.05), seed=2)  # fmt: skip
    receiver = Transport(parse_url("udpin:127.0.0.1:0"))
    sender = Transport(parse_url(f"udpout:127.0.0.1:{receiver.local_port}"), impairment=link)
    got = []
    try:
        for k in range(300):
            sender.send(struct.pack("<I", k))
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline:
            sender.flush()
            got += [struct.unpack("<I", data)[0] for _, data in receiver.receive()]
            if sender._out.next_due_s() is None and len(got) == sender._out.counts["delivered"]:
                break
            time.sleep(0.005)
    finally:
        sender.close()
        receiver.close()
    counts = sender.impairment_counts["out"]
    assert counts["units"] == 300
    assert len(got) == counts["delivered"] == 300 - counts["lost"] + counts["duplicated"]
    assert 10 < counts["lost"] < 60 and counts["duplicated"] > 0


# ---------------------------------------------------------------- the JSON lockstep
class ArduPilotLike(threading.Thread):
    """SITL's lockstep (SIM_JSON.cpp): send frame N, wait for a state frame; with none
    within ``resend_s`` send frame N again (same count); N + 1 only after a reply."""

    def __init__(self, port, frames, resend_s=0.05, give_up_s=5.0):
        super().__init__(daemon=True)
        self.port, self.frames, self.resend_s, self.give_up_s = port, frames, resend_s, give_up_s
        self.sent = self.resends = self.replies = 0
        self.stalled = False

    def run(self):
        pwm = [1500] * 16
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.bind(("127.0.0.1", 0))
            sock.settimeout(self.resend_s)
            frame = 0
            while frame < self.frames:
                sock.sendto(struct.pack("<HHI16H", 18458, 400, frame, *pwm),
                            ("127.0.0.1", self.port))  # fmt: skip
                self.sent += 1
                waited = 0.0
                while True:
                    try:
                        sock.recv(65535)
                        self.replies += 1
                        frame += 1
                        break
                    except TimeoutError:
                        waited += self.resend_s
                        if waited >= self.give_up_s:
                            self.stalled = True
                            return
                        self.resends += 1
                        sock.sendto(struct.pack("<HHI16H", 18458, 400, frame, *pwm),
                                    ("127.0.0.1", self.port))  # fmt: skip


pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")  # SITL falls silent at the end


def _lockstep(link, frames, answer_duplicates=None, give_up_s=5.0):
    from auvsim.physics.simulator import Simulator
    from auvsim.runs.sitl import run_sitl

    endpoint = JsonSitlEndpoint("127.0.0.1", 0, timeout_s=2.0, impairment=link,
                                answer_duplicates=answer_duplicates)  # fmt: skip
    sitl = ArduPilotLike(endpoint.port, frames, give_up_s=give_up_s)
    sitl.start()
    dt = 1.0 / 400
    record = run_sitl(endpoint, None, sim=Simulator(timestep_s=dt, control_period_s=dt),
                      startup_timeout_s=5.0)  # fmt: skip
    sitl.join(10.0)
    return record, sitl, endpoint


def test_json_lockstep_under_5_percent_loss_each_way_keeps_every_frame_and_no_failsafe():
    link = parse_impairment("loss=0.05,seed=4")
    record, sitl, endpoint = _lockstep(link, 400)
    meta = record.metadata
    counts = meta["link_impairment"]
    assert not sitl.stalled and sitl.replies >= 400
    assert counts["in"]["lost"] > 5 and counts["out"]["lost"] > 5
    # every frame stepped once: the frame counts seen are 0..399, in order, none lost
    frames = record["frame_count"][:-1]
    assert np.array_equal(frames, np.arange(len(frames))) and len(frames) >= 399
    assert meta["lost_frames"] == 0 and meta["end"] == "sitl silent"
    assert np.all(record["sitl_link_ok"][:-1] == 1.0)  # 0 fail-safe steps while SITL ran
    # a lost reply: SITL re-sent, the endpoint answered the re-send with the same state
    assert meta["resent_replies"] >= counts["out"]["lost"] - 1
    assert sitl.resends >= counts["out"]["lost"] + counts["in"]["lost"] - 2


def test_json_lockstep_without_answering_re_sends_stalls_at_the_first_lost_reply():
    link = LinkImpairment(outgoing=Impairment(loss=0.05), seed=4)
    record, sitl, endpoint = _lockstep(link, 400, answer_duplicates=False, give_up_s=1.0)
    first_lost = endpoint.impairment_counts["out"]["lost"]
    assert first_lost == 1 and sitl.stalled  # the limit: one lost reply ends the lockstep
    assert sitl.replies < 400 and record.metadata["resent_replies"] == 0


def test_json_lockstep_tolerates_latency_and_jitter_in_order():
    link = parse_impairment("latency_ms=2,jitter_ms=3,seed=1")
    record, sitl, _ = _lockstep(link, 100)
    assert not sitl.stalled and sitl.replies >= 100
    frames = record["frame_count"][:-1]
    assert np.array_equal(frames, np.arange(len(frames)))
    assert math.isclose(record["t_s"][len(frames) - 1], (len(frames) - 1) / 400, abs_tol=1e-9)


def test_zero_length_datagrams_are_units_like_any_other():
    """An empty datagram (a zero payload) takes its draws and is delivered or lost as any
    other, in the counts exactly; the one after it is unaffected."""
    link = LinkImpairment(outgoing=Impairment(loss=0.5), seed=9)
    receiver = Transport(parse_url("udpin:127.0.0.1:0"))
    sender = Transport(parse_url(f"udpout:127.0.0.1:{receiver.local_port}"), impairment=link)
    units = [b"" if k % 2 else struct.pack("<I", k) for k in range(40)]
    got = []
    try:
        for unit in units:
            sender.send(unit)
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and len(got) < sender._out.counts["delivered"]:
            sender.flush()
            got += [data for _, data in receiver.receive()]
            time.sleep(0.005)
    finally:
        sender.close()
        receiver.close()
    lost = _draws(np.random.SeedSequence([9, 2]).spawn(2)[0], 40)[:, 0] < 0.5
    assert got == [u for u, gone in zip(units, lost, strict=True) if not gone]
    assert b"" in got and sender.impairment_counts["out"]["lost"] == int(lost.sum())
