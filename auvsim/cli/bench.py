"""``auvsim bench``: one benchmark per run, chosen by a mode flag (mutually exclusive).

Without a flag, the cost of the hydrodynamics callback against the bare MuJoCo step
(:mod:`auvsim.bench.physics`, both measured in the same run on the same model: machines here
are noisy, only ratios are meaningful); ``--synthesis`` times the NHSF synthesis
(:mod:`auvsim.bench.synthesis`), ``--rerun`` the cost of a rerun recording
(:mod:`auvsim.bench.rerun`), ``--fleet`` N vehicles per step (:mod:`auvsim.bench.fleet`),
``--convergence`` the physics step's integrator and size against a 1 ms RK4 reference and
speed at equal accuracy beside PythonVehicleSimulator (:mod:`auvsim.bench.convergence`),
``--campaign-steps SPEC`` a campaign's per-run metrics at 10, 20 and 50 ms physics steps
(:mod:`auvsim.bench.campaign_steps`), ``--lockstep`` the real autopilots' lockstep runs
(:mod:`auvsim.bench.lockstep`).
Printed, never asserted.
"""

from __future__ import annotations

import os

from auvsim.bench.peer import ENV
from auvsim.cli.arguments import positive_float, positive_int
from auvsim.errors import ConfigError

STEPS, REPEATS = 5000, 5
CONVERGENCE_REPEATS = 3


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "bench",
        help="benchmarks: the physics step (default), the NHSF synthesis, a rerun recording, "
        "a fleet of vehicles, the physics step's convergence or the autopilots' lockstep",
    )
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument(
        "--synthesis",
        action="store_true",
        help="time the NHSF synthesis per Taylor order instead of the physics step",
    )
    mode.add_argument(
        "--rerun", action="store_true", help="cost of a rerun recording on a headless run"
    )
    mode.add_argument(
        "--fleet",
        action="store_true",
        help="vehicle-steps/s for N = 1, 10, 100, 1000 vehicles per step beside bare stepping",
    )
    mode.add_argument(
        "--env",
        action="store_true",
        help="Gymnasium env steps/s (single; vector N = 1, 64, 1000) beside the core's and "
        "the fleet's own step",
    )
    mode.add_argument(
        "--convergence",
        action="store_true",
        help="trajectory error of the 600 s steering run per integrator and physics step "
        "against RK4 at 1 ms, and speed at equal accuracy beside PythonVehicleSimulator "
        f"(its folder from ${ENV} or ../shared/benchmarks/)",
    )
    mode.add_argument(
        "--campaign-steps",
        metavar="SPEC",
        help="a campaign spec's first chunk at physics steps of 10, 20 and 50 ms: every "
        "per-run metric's difference from the 10 ms run (the evidence for its timestep_s)",
    )
    mode.add_argument(
        "--lockstep",
        action="store_true",
        help="real-time factor and wall-time split of PX4 (250 Hz) and ArduSub (400 Hz) SITL "
        "in lockstep, beside an instant echo peer; run one SITL at a time",
    )
    parser.add_argument(
        "--px4",
        metavar="DIR",
        help="--lockstep: PX4 SITL build folder (bin/px4, etc/); default $AUVSIM_PX4_SITL",
    )
    parser.add_argument(
        "--ardusub",
        metavar="DIR",
        help="--lockstep: ArduSub SITL folder (ardusub, sub.parm); default $AUVSIM_ARDUSUB_SITL",
    )
    parser.add_argument(
        "--sim-time",
        type=positive_float,
        nargs=2,
        metavar=("PX4_S", "ARDUSUB_S"),
        help="--lockstep: simulated time of each run [s] (default: 60 30; PX4's includes its "
        "start-up, about 10 s of real time)",
    )
    parser.add_argument(
        "--steps",
        type=positive_int,
        help=f"physics step benchmark: steps per timing (default: {STEPS})",
    )
    parser.add_argument(
        "--repeats",
        type=positive_int,
        help=f"physics step and convergence benchmarks: timings, the best is kept "
        f"(default: {REPEATS})",
    )
    parser.set_defaults(func=_bench)


def _bench(args) -> int:
    modes = ("synthesis", "rerun", "fleet", "env", "convergence", "campaign_steps", "lockstep")
    mode = next((m for m in modes if getattr(args, m)), None)
    if mode == "convergence" and args.steps is not None:
        raise ConfigError("--steps: only for the physics step benchmark, not --convergence")
    if mode not in (None, "convergence") and (args.steps is not None or args.repeats is not None):
        flag = mode.replace("_", "-")
        raise ConfigError(f"--steps/--repeats: only for the physics step benchmark, not --{flag}")
    given = [f for f in ("px4", "ardusub", "sim_time") if getattr(args, f) is not None]
    if given and not args.lockstep:
        flag = "--" + given[0].replace("_", "-")
        raise ConfigError(f"{flag}: only with --lockstep")
    if args.lockstep:
        from auvsim.bench.lockstep import ARDUSUB_SIM_S, PX4_SIM_S, print_report

        px4_s, sub_s = args.sim_time or (PX4_SIM_S, ARDUSUB_SIM_S)
        print_report(
            args.px4 or os.environ.get("AUVSIM_PX4_SITL"),
            args.ardusub or os.environ.get("AUVSIM_ARDUSUB_SITL"),
            px4_s,
            sub_s,
        )
        return 0
    if args.convergence:
        from auvsim.bench.convergence import print_report

        print_report(args.repeats or CONVERGENCE_REPEATS)
        return 0
    if args.campaign_steps:
        from auvsim.bench.campaign_steps import print_report

        print_report(args.campaign_steps)
        return 0
    if args.env:
        from auvsim.bench.env import print_report

        print_report()
        return 0
    if args.fleet:
        from auvsim.bench.fleet import print_report

        print_report()
        return 0
    if args.rerun:
        from auvsim.bench.rerun import print_report

        print_report()
    elif args.synthesis:
        from auvsim.bench.synthesis import print_report
        from auvsim.physics.vehicle import load_vehicle

        print_report(load_vehicle().params)
    else:
        from auvsim.bench.physics import print_report

        print_report(args.steps or STEPS, args.repeats or REPEATS)
    return 0
