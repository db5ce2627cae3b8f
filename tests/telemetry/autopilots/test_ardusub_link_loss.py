"""The real ArduSub in lockstep over an impaired JSON link (issue 30, item 2), with the
binary of the ``ardusub_sitl`` fixture (skipped without it): the shipped ``ardusub_infante``
with a ``[link.autopilot]`` table losing datagrams each way (:mod:`auvsim.scenarios.link_table`).

What lockstep tolerates: every lost datagram costs SITL one re-send after a second of wall
time (``SIM_JSON.cpp``); the endpoint answers a re-sent frame with the reply it already sent
(a lost reply) or steps it for the first time (a lost servo packet), so no frame is stepped
twice, none is skipped, and no step is a fail-safe one (``sitl_link_ok`` all 1). The limit
is the wall time: at loss p each way about 2 p frames in 400 per simulated second cost a
second each (docs/faults.md §4 has the measured rate)."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from auvsim.scenarios.tomlconfig import shipped_dir
from tests.telemetry.autopilots.test_ardusub_sitl import SUB_STABILIZE

LOSS = 0.002  # each way: about 1.6 lost datagrams per simulated second at 400 frames/s
DURATION_S = 30


@pytest.mark.slow
def test_ardusub_lockstep_through_json_link_loss_keeps_every_frame(boot_ardusub, tmp_path):
    text = (shipped_dir() / "autopilot" / "ardusub_infante.toml").read_text(encoding="utf-8")
    path = tmp_path / "ardusub_lossy.toml"
    path.write_text(text + f"\n[link.autopilot]\nloss = {LOSS}\nseed = 5\n", encoding="utf-8")
    started = time.monotonic()
    with boot_ardusub(str(path), ["--duration", str(DURATION_S)], speedup=4,
                      mode=SUB_STABILIZE) as run:  # fmt: skip
        with run.gcs.lock:  # ahead, slowly: the vehicle flies while the link loses
            run.gcs.rc_override = [1500, 1500, 1500, 1500, 1600, 1500, 1500, 1500]
        record = run.finished(600.0)
    wall_s = time.monotonic() - started
    meta = record.metadata
    counts = meta["link_impairment"]
    summary = {
        k: meta[k]
        for k in (
            "end",
            "frames",
            "duplicates",
            "replies",
            "lost_frames",
            "resent_replies",
            "frame_rate_hz",
            "steps_per_frame",
        )
    }
    summary.update(link_impairment=counts, wall_s=wall_s,
                   simulated_s=float(record["t_s"][-1]))  # fmt: skip
    (tmp_path / "summary.json").write_text(json.dumps(summary, indent=1))
    print(json.dumps(summary, indent=1))
    assert meta["outcome"] == "completed" and meta["end"] == "duration"
    assert counts["out"]["lost"] > 0 and counts["in"]["lost"] > 0
    # every lost reply was answered again from the one sent, never stepped twice
    assert meta["resent_replies"] == counts["out"]["lost"]
    assert meta["lost_frames"] == 0
    assert np.all(record["sitl_link_ok"] == 1.0)  # 0 fail-safe steps
    assert meta["steps_per_frame"] == 1 and meta["frame_rate_hz"] == 400
    # one record row per frame stepped: the simulated time is the frames' (none skipped)
    assert len(record) == pytest.approx(DURATION_S * 400, abs=2)
