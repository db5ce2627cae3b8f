"""``auvsim bench``: one benchmark per run, chosen by a mode flag (mutually exclusive).

Without a flag, the cost of the hydrodynamics callback against the bare MuJoCo step
(:mod:`auvsim.bench.physics`, both measured in the same run on the same model: machines here
are noisy, only ratios are meaningful); ``--synthesis`` times the NHSF synthesis
(:mod:`auvsim.bench.synthesis`), ``--rerun`` the cost of a rerun recording
(:mod:`auvsim.bench.rerun`), ``--fleet`` N vehicles per step (:mod:`auvsim.bench.fleet`),
``--convergence`` the physics step's integrator and size against a 1 ms RK4 reference and
speed at equal accuracy beside PythonVehicleSimulator (:mod:`auvsim.bench.convergence`).
Printed, never asserted.
"""

from __future__ import annotations

from auvsim.bench.peer import ENV
from auvsim.cli.arguments import positive_int
from auvsim.errors import ConfigError

STEPS, REPEATS = 5000, 5
CONVERGENCE_REPEATS = 3


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "bench",
        help="benchmarks: the physics step (default), the NHSF synthesis, a rerun recording "
        "or a fleet of vehicles",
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
        "--convergence",
        action="store_true",
        help="trajectory error of the 600 s steering run per integrator and physics step "
        "against RK4 at 1 ms, and speed at equal accuracy beside PythonVehicleSimulator "
        f"(its folder from ${ENV} or ../shared/benchmarks/)",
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
    mode = next(
        (m for m in ("synthesis", "rerun", "fleet", "convergence") if getattr(args, m)), None
    )
    if mode == "convergence" and args.steps is not None:
        raise ConfigError("--steps: only for the physics step benchmark, not --convergence")
    if mode not in (None, "convergence") and (args.steps is not None or args.repeats is not None):
        raise ConfigError(f"--steps/--repeats: only for the physics step benchmark, not --{mode}")
    if args.convergence:
        from auvsim.bench.convergence import print_report

        print_report(args.repeats or CONVERGENCE_REPEATS)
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
