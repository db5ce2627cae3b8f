"""``auvsim bench --lockstep`` without the real autopilots: the echo-peer baselines run (own
processes, loopback only) and each missing autopilot is skipped with its reason. Nothing is
timed against a limit: only that the report says what it measured."""

from __future__ import annotations

from auvsim.bench.lockstep import print_report


def test_lockstep_bench_runs_the_echo_peers_and_skips_what_is_missing(tmp_path, capsys):
    print_report(None, str(tmp_path / "nowhere"), px4_sim_s=0.4, ardusub_sim_s=0.2)
    out = capsys.readouterr().out
    assert out.count("echo peer (auvsim's ceiling)") == 2 and out.count("0 fail-safe steps") == 2
    assert "PX4 SITL: skipped (no folder: set AUVSIM_PX4_SITL / --px4)" in out
    assert f"ArduSub SITL: skipped ('{tmp_path / 'nowhere'}' is not a folder)" in out
    assert "79 lockstep steps, 0.20 s simulated" in out  # ArduSub: 80 frames, the first starts
