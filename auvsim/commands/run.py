"""``auvsim run steering``: a headless yaw-step run that writes its record and a summary."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from auvsim.runner import run_steering
from auvsim.simulator import Simulator
from auvsim.vehicle import DEFAULT_MODEL, load_vehicle
from controllers.base import LinearStateFeedback

#: Desired yaw angles of the steering experiment, one every 200 s (paper §5.1) [deg].
STEERING_YAW_DEG = (30.0, -20.0, 10.0)
STEERING_SWITCH_S = 200.0
FIN_LIMIT_RAD = math.radians(45.0)
#: Paper eq. (29a), u = -1.35 v + 1.95 r + 1.0 (psi - psi_d): placeholder until the
#: synthesised NHSF law is wired in (issue 3). As u = -K x:
PAPER_FIRST_ORDER_GAIN = (1.35, -1.95, -1.0)


def register(subparsers) -> None:
    parser = subparsers.add_parser("run", help="run an experiment headless and record it")
    parser.add_argument("scenario", choices=["steering"], help="experiment to run")
    parser.add_argument("--duration", type=float, default=600.0, help="simulated time [s]")
    parser.add_argument("--out", type=Path, default=Path("runs"), help="output directory")
    parser.add_argument("--model", type=Path, default=DEFAULT_MODEL, help="MJCF model file")
    parser.set_defaults(func=_run)


def step_reference(yaw_deg=STEERING_YAW_DEG, switch_s: float = STEERING_SWITCH_S):
    """psi_d(t): the listed angles [deg], each held for ``switch_s`` seconds, in rad."""
    yaw_rad = [math.radians(a) for a in yaw_deg]

    def reference(t_s: float) -> float:
        return yaw_rad[min(int(t_s // switch_s), len(yaw_rad) - 1)]

    return reference


def _run(args) -> int:
    sim = Simulator(load_vehicle(args.model))
    controller = LinearStateFeedback(PAPER_FIRST_ORDER_GAIN, FIN_LIMIT_RAD)
    path = args.out / "steering.npz"
    start = time.perf_counter()
    record = run_steering(
        controller,
        step_reference(),
        args.duration,
        sim=sim,
        record_path=path,
        metadata={"scenario": "steering", "controller": "paper eq. 29a (linear)"},
    )
    wall_s = time.perf_counter() - start
    error_deg = np.degrees(record["yaw_rad"] - record["yaw_desired_rad"])
    print(f"steering: {len(record)} samples over {record['t_s'][-1]:.1f} s simulated")
    print(f"  final yaw error      {error_deg[-1]:+.4f} deg")
    print(f"  max |rudder|         {np.degrees(np.abs(record['rudder_rad']).max()):.2f} deg")
    print(f"  mean surge speed     {record['u_m_s'].mean():.3f} m/s")
    print(f"  wall time            {wall_s:.2f} s ({record['t_s'][-1] / wall_s:.0f}x real time)")
    print(f"  record               {path}")
    return 0
