"""``auvsim reproduce``: the paper's experiments, figures and ``report.md`` in one command."""

from __future__ import annotations

from pathlib import Path

from auvsim.cli.arguments import add_model_argument, model_path

#: Names of auvsim.experiments.reproduce.EXPERIMENTS, kept here so that --help needs no heavy
#: import (tests/experiments/test_reproduce.py checks that they agree).
EXPERIMENT_NAMES = ("synthesis", "steering", "frequency", "robustness", "paths", "gain",
                    "beyond")  # fmt: skip


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "reproduce",
        help="run every experiment of the paper, write figures and report.md",
        description="Runs the paper's §5 experiments in MuJoCo and writes PNG figures, "
        "run records (runs/*.npz), rerun recordings (rrd/*.rrd) and report.md to --out.",
    )
    parser.add_argument("--out", type=Path, default=Path("reproduction"), help="output directory")
    parser.add_argument(
        "--only",
        nargs="+",
        choices=EXPERIMENT_NAMES,
        help="run only these experiments (default: every section of the paper; 'beyond', the "
        "design beyond the paper, runs only when named)",
    )
    parser.add_argument("--no-rerun", action="store_true", help="skip the .rrd recordings")
    add_model_argument(parser)
    parser.set_defaults(func=_run)


def _run(args) -> int:
    from auvsim.experiments.reproduce import reproduce
    from auvsim.physics.vehicle import load_vehicle

    report = reproduce(
        args.out,
        only=tuple(args.only) if args.only else None,
        vehicle=load_vehicle(model_path(args)),
        rerun=not args.no_rerun,
    )
    print(f"report: {report}")
    return 0
