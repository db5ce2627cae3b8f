"""``auvsim learn SCENARIO``: train a heading policy on the fleet and score it beside NHSF.

Augmented random search (:mod:`auvsim.envs.ars`) on the vector environment of SCENARIO (a
heading scenario, e.g. ``heading_learn``), then the learned policy, the scenario's NHSF
law and AFPID on held-out seeds of ``--evaluate`` (default SCENARIO; its whole run) and,
with ``--robustness SPEC``, on a campaign's rows (:mod:`auvsim.envs.learning`). Writes
``policy.json``, ``learning_curve.png``, ``table.txt``, ``table.json`` into ``--out``.
Needs the ``gym`` extra (``pip install 'auvsim[gym]'``).
"""

from __future__ import annotations

import sys

from auvsim.cli.arguments import add_out_argument, positive_float, positive_int
from auvsim.errors import ConfigError

#: :class:`auvsim.envs.ars.ArsSettings` fields as options: name -> (type, default, help).
ARS_OPTIONS = {
    "iterations": (positive_int, 40, "ARS iterations"),
    "directions": (positive_int, 16, "ARS directions D per iteration"),
    "best": (positive_int, 8, "ARS best directions b <= D used in the step"),
    "episodes": (
        positive_int,
        2,
        "seeds per direction and iteration (vehicles: (2D + 1) x this)",
    ),
    "step_size": (positive_float, 0.02, "ARS alpha"),
    "noise": (positive_float, 0.03, "ARS nu"),
    "degree": (positive_int, 1, "policy degree: 1 linear, 2 quadratic in the observation"),
    "seed": (int, 0, "trainer seed"),
}


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "learn", help="train a heading policy (ARS on the fleet) and score it beside NHSF, AFPID"
    )
    parser.add_argument("scenario", help="heading scenario to train on, e.g. heading_learn")
    parser.add_argument(
        "--evaluate",
        metavar="SCENARIO",
        help="scenario of the held-out episodes (default: SCENARIO)",
    )
    parser.add_argument(
        "--robustness",
        metavar="SPEC",
        help="also score on a campaign spec's rows, e.g. "
        "auvsim/scenarios/campaigns/robustness.toml",
    )
    for name, (kind, default, text) in ARS_OPTIONS.items():
        parser.add_argument("--" + name.replace("_", "-"), type=kind, default=default, help=text)
    parser.add_argument("--seeds", type=positive_int, default=10, help="held-out episodes")
    parser.add_argument(
        "--episode",
        type=positive_float,
        metavar="S",
        help="training episode [s] (default: the scenario's [env] episode_s)",
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=1,
        help="processes the training fleet is split over (the same policy; default 1)",
    )
    add_out_argument(parser, "learn")
    parser.set_defaults(func=_learn)


def _learn(args) -> int:
    try:
        from auvsim.envs.ars import ArsSettings
        from auvsim.envs.learning import learn
    except ModuleNotFoundError as exc:
        raise ConfigError(f"auvsim learn: {exc}") from exc
    settings = ArsSettings(**{name: getattr(args, name) for name in ARS_OPTIONS})
    settings.check()
    env = {} if args.episode is None else {"episode_s": args.episode}

    def progress(iteration: int, mean_return: float) -> None:
        print(
            f"iteration {iteration + 1:3d}/{settings.iterations}: mean return of W "
            f"{mean_return:9.3f}",
            file=sys.stderr,
            flush=True,
        )

    summary = learn(
        args.scenario,
        args.out,
        settings,
        evaluate=args.evaluate,
        seeds=args.seeds,
        robustness=args.robustness,
        progress=progress,
        workers=args.workers,
        **env,
    )
    print(summary["text"], end="")
    print(f"wrote {args.out}/policy.json, learning_curve.png, table.txt, table.json")
    return 0
