"""``auvsim hil`` and ``auvsim sitl`` carry the scenario's world: the paper's w1 pushes the
hull whatever the autopilot commands, and the record holds the w1 applied.

The autopilot here is the instant stand-in of the lockstep benchmark
(:mod:`auvsim.bench.echo_peer`, its own process on loopback: fixed fins and thrust), so the
hull's motion differs from a quiet run's only by the disturbance. The real PX4 and ArduSub
fly the same scenario tables in the SITL tests.
"""

from __future__ import annotations

import socket
import subprocess
import sys

import numpy as np
import pytest

from auvsim.cli.main import main
from auvsim.scenarios.scenario import DisturbanceConfig, NoiseConfig

DISTURBANCE = """
[disturbance]
c_s1 = 1.0
c_s2 = 0.5                 # unequal: the moment is not the force
c_s3 = 0.1
sample_time_s = 0.1
[disturbance.process]
kind = "band_limited"
psd = 10.0
[disturbance.measurement]
kind = "none"
"""
#: The stream the table above gives (auvsim/scenarios/scenario.py), seeded by [sensors] seed.
STREAM = DisturbanceConfig(1.0, 0.5, 0.1, 0.1, NoiseConfig("band_limited", psd=10.0),
                           NoiseConfig("none"))  # fmt: skip


def _free_port(kind) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _fly(tmp_path, command: str, scenario_text: str, seconds: float) -> np.lib.npyio.NpzFile:
    kind = "px4" if command == "hil" else "ardusub"
    port = _free_port(socket.SOCK_STREAM if kind == "px4" else socket.SOCK_DGRAM)
    scenario = tmp_path / f"{command}.toml"
    url = f"tcpin:127.0.0.1:{port}" if kind == "px4" else f"udpin:127.0.0.1:{port}"
    scenario.write_text(
        f'[autopilot]\nkind = "{kind}"\nurl = "{url}"\nduration_s = {seconds}\n'
        "[start]\ndepth_m = 5.0\nyaw_deg = 0.0\nspeed_m_s = 2.0\nat_rest = false\n"
        '[sensors]\npreset = "typical"\nseed = 3\n' + scenario_text,
        encoding="utf-8",
    )
    peer = subprocess.Popen(
        [sys.executable, "-m", "auvsim.bench.echo_peer", kind, str(port), "60"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    out = tmp_path / f"out_{command}_{len(scenario_text)}"
    try:
        args = [command, str(scenario), "--out", str(out)]
        if command == "hil":
            args += ["--connect-timeout", "20", "--startup-timeout", "20"]
        else:
            args += ["--startup-timeout", "20"]
        assert main(args) == 0
    finally:
        peer.kill()
        peer.wait(10)
    return np.load(out / f"{command}.npz", allow_pickle=True)


@pytest.mark.parametrize("command", ["hil", "sitl"])
def test_the_papers_disturbance_acts_under_an_autopilot(tmp_path, command):
    disturbed = _fly(tmp_path, command, DISTURBANCE, 8.0)
    quiet = _fly(tmp_path, command, "", 8.0)
    t = disturbed["t_s"]
    w1, _ = STREAM.make_noises(3)
    np.testing.assert_array_equal(disturbed["w1_n"], [w1(x) for x in t])
    assert np.count_nonzero(disturbed["w1_n"]) > 0.9 * len(t)
    assert not np.any(quiet["w1_n"]) and not np.any(quiet["w2_rad"])
    # the same commands from the stand-in, so the sway differs by the disturbance alone
    n = min(len(t), len(quiet["t_s"]))
    assert np.abs(disturbed["v_m_s"][:n] - quiet["v_m_s"][:n]).max() > 1e-3
