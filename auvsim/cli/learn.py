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
    parser.add_argument("--iterations", type=positive_int, default=40, help="ARS iterations")
    parser.add_argument(
        "--directions", type=positive_int, default=16, help="ARS directions D per iteration"
    )
    parser.add_argument(
        "--best", type=positive_int, default=8, help="ARS best directions b <= D used in the step"
    )
    parser.add_argument(
        "--episodes",
        type=positive_int,
        default=2,
        help="seeds per direction and iteration (vehicles: (2D + 1) x this)",
    )
    parser.add_argument("--step-size", type=positive_float, default=0.02, help="ARS alpha")
    parser.add_argument("--noise", type=positive_float, default=0.03, help="ARS nu")
    parser.add_argument(
        "--degree",
        type=positive_int,
        default=1,
        help="policy degree: 1 linear, 2 quadratic in the observation",
    )
    parser.add_argument("--seed", type=int, default=0, help="trainer seed")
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
    settings = ArsSettings(
        iterations=args.iterations,
        directions=args.directions,
        best=args.best,
        step_size=args.step_size,
        noise=args.noise,
        episodes=args.episodes,
        degree=args.degree,
        seed=args.seed,
    )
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
