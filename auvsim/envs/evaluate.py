"""Policies scored on the same episodes by the same metrics (:mod:`auvsim.runs.metrics`).

:func:`episode_record` runs one policy through a single environment and returns the
episode's record (as ``auvsim run`` records a run); :func:`score` the per-episode values
of :data:`COLUMNS` over held-out seeds; :func:`table` the summary rows. Yaw error is the
true one, ``wrap(psi - psi_d)`` (:func:`auvsim.runs.metrics.yaw_error_rad`), pooled over
every sample of every episode; fin activity is the 99th percentile of |rudder|
(:func:`auvsim.runs.metrics.rudder_amplitude`) and the RMS rate of the rudder command.
"""

from __future__ import annotations

import math

import numpy as np

from auvsim.runs.metrics import RUDDER_PERCENTILE, rudder_amplitude, yaw_error_rad

#: Columns of :func:`table`.
COLUMNS = ("yaw_error_median_deg", "yaw_error_p95_deg", "rudder_p99_deg",
           "rudder_rate_rms_deg_s", "diverged")  # fmt: skip


def episode_record(env, policy, seed: int):
    """The record of ``policy``'s episode through ``env`` from ``reset(seed=seed)``; its last
    row holds the policy's action at the final state. A diverged episode's record ends at
    its last good state (``metadata["outcome"]`` says so)."""
    if hasattr(policy, "reset"):
        policy.reset()
    obs, info = env.reset(seed=seed)
    while True:
        obs, _, terminated, truncated, info = env.step(policy(obs, info["t_s"]))
        if terminated or truncated:
            break
    if info["outcome"].startswith("diverged"):  # closed by the core at the last good state
        return env.unwrapped.record
    return env.unwrapped.finish_record(policy(obs, info["t_s"]))


def score(env, policy, seeds) -> dict[str, np.ndarray]:
    """Pooled |yaw error| samples [deg], per-episode rudder p99 [deg] and rudder command
    rate RMS [deg/s], and whether each episode diverged or left its envelope."""
    errors, p99, rate, diverged = [], [], [], []
    dt = env.unwrapped.control_period_s
    for seed in seeds:
        record = episode_record(env, policy, int(seed))
        outcome = record.metadata.get("stopped", "")
        bad = record.metadata["outcome"] != "completed" or outcome.startswith(
            ("diverg", "yaw error", "depth error", "distance"))  # fmt: skip
        diverged.append(bad)
        errors.append(np.degrees(np.abs(yaw_error_rad(record["yaw_rad"],
                                                      record["yaw_desired_rad"]))))  # fmt: skip
        p99.append(math.degrees(rudder_amplitude(record["rudder_rad"], RUDDER_PERCENTILE)[1]))
        d = np.diff(record["rudder_cmd_rad"]) / dt
        rate.append(math.degrees(math.sqrt(float(np.mean(d * d)))) if d.size else math.nan)
    return {"yaw_error_deg": np.concatenate(errors), "rudder_p99_deg": np.array(p99),
            "rudder_rate_rms_deg_s": np.array(rate), "diverged": np.array(diverged)}  # fmt: skip


def table(scores: dict[str, dict]) -> list[dict]:
    """One row per policy name: :data:`COLUMNS` (medians of the per-episode values)."""
    rows = []
    for name, s in scores.items():
        e = s["yaw_error_deg"]
        rows.append({
            "policy": name,
            "yaw_error_median_deg": float(np.median(e)),
            "yaw_error_p95_deg": float(np.percentile(e, 95)),
            "rudder_p99_deg": float(np.median(s["rudder_p99_deg"])),
            "rudder_rate_rms_deg_s": float(np.median(s["rudder_rate_rms_deg_s"])),
            "diverged": int(np.sum(s["diverged"])),
            "episodes": int(len(s["diverged"])),
        })  # fmt: skip
    return rows


def format_table(rows: list[dict]) -> str:
    """The rows as a fixed-width text table."""
    head = (f"{'policy':18s} {'|e| median':>11s} {'|e| p95':>9s} {'rudder p99':>11s} "
            f"{'rate RMS':>10s} {'diverged':>9s}")  # fmt: skip
    lines = [head, f"{'':18s} {'[deg]':>11s} {'[deg]':>9s} {'[deg]':>11s} {'[deg/s]':>10s}"]
    for r in rows:
        lines.append(
            f"{r['policy']:18s} {r['yaw_error_median_deg']:11.3f} {r['yaw_error_p95_deg']:9.3f} "
            f"{r['rudder_p99_deg']:11.3f} {r['rudder_rate_rms_deg_s']:10.3f} "
            f"{r['diverged']:4d}/{r['episodes']:<4d}"
        )
    return "\n".join(lines)
