"""``auvsim bench``: cost of the hydrodynamics callback against the bare MuJoCo step.

``--synthesis`` times the NHSF synthesis instead (:mod:`auvsim.bench.synthesis`), ``--rerun``
the cost of a rerun recording (:mod:`auvsim.bench.rerun`), ``--fleet`` N vehicles per step
(:mod:`auvsim.bench.fleet`); the physics step is
:mod:`auvsim.bench.physics`.

Both are measured in the same run on the same model (machines here are noisy); only
ratios are meaningful. Printed, never asserted.
"""

from __future__ import annotations

from auvsim.cli.arguments import positive_int


def register(subparsers) -> None:
    parser = subparsers.add_parser("bench", help="benchmark the physics step")
    parser.add_argument("--steps", type=positive_int, default=5000, help="physics steps per timing")
    parser.add_argument("--repeats", type=positive_int, default=5, help="timings (best is kept)")
    parser.add_argument(
        "--synthesis",
        action="store_true",
        help="time the NHSF synthesis per Taylor order instead of the physics step",
    )
    parser.add_argument(
        "--rerun", action="store_true", help="cost of a rerun recording on a headless run"
    )
    parser.add_argument(
        "--fleet",
        action="store_true",
        help="vehicle-steps/s for N = 1, 10, 100, 1000 vehicles per step beside bare stepping",
    )
    parser.set_defaults(func=_bench)


def _bench(args) -> int:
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

        print_report(args.steps, args.repeats)
    return 0
