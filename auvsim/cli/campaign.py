"""``auvsim campaign SCENARIO --runs N``: Monte Carlo over noise seeds on a pool of workers."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from auvsim.cli.arguments import positive_float, positive_int
from auvsim.errors import ConfigError
from auvsim.physics.vehicle import DEFAULT_MODEL


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "campaign",
        help="Monte Carlo: one steering scenario over many noise seeds",
        description="Runs a steering scenario once per seed (seed0, seed0 + 1, ...) on a local "
        "process pool or a Dask cluster and writes campaign.json and campaign.csv to --out.",
    )
    parser.add_argument(
        "scenario",
        help="steering scenario name or TOML path, or a robustness campaign spec (TOML with "
        "[parameters]; see auvsim/scenarios/campaigns/robustness.toml)",
    )
    parser.add_argument(
        "--runs", type=positive_int, help="number of seeds (>= 1, default 20; a spec sets its own)"
    )
    parser.add_argument("--seed0", type=int, default=0, help="first seed")
    parser.add_argument(
        "--engine",
        default="process",
        help="where runs go: serial, process or dask",
    )
    parser.add_argument("--workers", type=positive_int, default=2, help="local worker processes")
    parser.add_argument("--address", help="Dask scheduler, e.g. tcp://10.0.0.5:8786 (dask only)")
    parser.add_argument("--duration", type=positive_float, help="simulated time per run [s]")
    parser.add_argument("--out", type=Path, default=Path("campaigns"), help="output directory")
    parser.add_argument("--model", type=Path, default=DEFAULT_MODEL, help="MJCF model file")
    parser.set_defaults(func=_run)


def _progress(done: int, total: int) -> None:
    print(f"\r{done}/{total} runs", end="\n" if done == total else "", file=sys.stderr, flush=True)


def _run(args) -> int:
    from auvsim.scenarios.campaign import is_campaign_spec

    if is_campaign_spec(args.scenario):
        return _run_spec(args)
    if args.runs is None:
        args.runs = 20

    from auvsim.experiments.campaign import METRICS, run_campaign
    from auvsim.scenarios.scenario import load_scenario, with_duration

    scenario = load_scenario(args.scenario)
    if scenario.follows_path:
        raise ConfigError(
            f"campaign {args.scenario}: a path-following scenario (it has a [path] table); "
            "the campaign's metrics (yaw MSE, R_a) are those of a steering scenario"
        )
    scenario = with_duration(scenario, args.duration)
    seeds = range(args.seed0, args.seed0 + args.runs)
    campaign = run_campaign(
        scenario, seeds, engine=args.engine, workers=args.workers, address=args.address,
        model_path=args.model, progress=_progress,
    )  # fmt: skip
    out = campaign.save(args.out / scenario.name)
    stats = campaign.statistics()
    done = sum(r["outcome"] == "completed" for r in campaign.runs)
    print(f"{scenario.name}: {done} of {len(campaign.runs)} runs completed on {args.engine} "
          f"in {campaign.wall_s:.1f} s")  # fmt: skip
    for name in METRICS:
        s = stats[name]
        print(f"  {name:18s} mean {s['mean']:.4g} ± {s['ci95']:.2g} (95 %), "
              f"std {s['std']:.3g}, range [{s['min']:.4g}, {s['max']:.4g}]")  # fmt: skip
    print(f"  results            {out}")
    return 0


def _run_spec(args) -> int:
    """A robustness spec: N vehicles per step, resumable Parquet results in --out/NAME."""
    from auvsim.experiments.robustness import format_summary, run_robustness
    from auvsim.scenarios.campaign import load_campaign_spec

    for flag, value in (("--runs", args.runs), ("--duration", args.duration)):
        if value is not None:
            raise ConfigError(f"{flag}: a campaign spec sets it ({args.scenario}); edit the spec")
    engine = args.engine
    spec, _ = load_campaign_spec(args.scenario)
    out = args.out / Path(args.scenario).stem
    start = time.perf_counter()
    path = run_robustness(spec, out, engine=engine, workers=args.workers, address=args.address,
                          model_path=args.model, progress=True)  # fmt: skip
    import json

    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    print(f"{Path(args.scenario).name}: {spec.runs} runs on {engine} in "
          f"{time.perf_counter() - start:.1f} s")  # fmt: skip
    print(format_summary(summary))
    print(f"  results {path}")
    return 0
