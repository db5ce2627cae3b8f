"""Benchmark: what a rerun recording adds to a headless steering run (printed, not asserted).

Three modes, interleaved and each kept at its fastest (the machine is shared): ``headless``
(the run and its NPZ-ready record only), ``columns`` (the same, then the whole record sent
to an ``.rrd`` file with ``send_columns``), ``live`` (every control step offered to the sink,
decimated to ``rate_hz`` rows per simulated second). Ratios against ``headless``.
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

from auvsim.physics.simulator import Simulator
from auvsim.physics.vehicle import load_vehicle
from auvsim.physics.visual_geometry import body_geoms
from auvsim.runs.loop import run_steering
from controllers.base import LinearStateFeedback
from telemetry.rerun.sink import RerunSink

#: Paper eq. (29a) as u = -K x: a cheap controller, so the ratio shows the sink's cost.
GAIN = (1.35, -1.95, -1.0)


def recording_overhead(duration_s: float = 600.0, rate_hz: float = 10.0, repeats: int = 3):
    """Wall times [s] of the three modes for a ``duration_s`` yaw-step run."""
    vehicle = load_vehicle()
    geoms = body_geoms(vehicle.model)
    tmp = Path(tempfile.mkdtemp(prefix="auvsim-bench-rerun-"))
    law = LinearStateFeedback(GAIN, math.radians(45))

    def run(mode: str) -> float:
        start = time.perf_counter()
        sink = None if mode == "headless" else RerunSink("save", tmp / f"{mode}.rrd", geoms=geoms,
                                                         rate_hz=rate_hz)  # fmt: skip
        observers = [sink.log_row] if mode == "live" else ()
        record = run_steering(law, lambda t: math.radians(30), duration_s,
                              sim=Simulator(vehicle), observers=observers)  # fmt: skip
        if mode == "columns":
            sink.log_record(record)
        if sink is not None:
            sink.close()
        return time.perf_counter() - start

    times = dict.fromkeys(("headless", "columns", "live"), math.inf)
    for _ in range(repeats):
        for mode in times:
            times[mode] = min(times[mode], run(mode))
    return times


def print_report(duration_s: float = 600.0, rate_hz: float = 10.0, repeats: int = 3) -> None:
    times = recording_overhead(duration_s, rate_hz, repeats)
    base = times["headless"]
    print(f"rerun recording overhead, {duration_s:g} s steering run, best of {repeats}:")
    print(f"  headless                        {base:7.3f} s")
    print(f"  + .rrd in columns after the run {times['columns']:7.3f} s   "
          f"ratio {times['columns'] / base:5.3f}  (goal <= 1.20)")  # fmt: skip
    print(f"  + live .rrd at {rate_hz:g} rows/s       {times['live']:7.3f} s   "
          f"ratio {times['live'] / base:5.3f}")  # fmt: skip
