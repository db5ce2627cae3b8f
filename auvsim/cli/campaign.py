"""``auvsim campaign``: a steering scenario over a sampler of runs, chunked and resumable.

Two forms, one engine (:mod:`auvsim.experiments.campaign`):

- ``auvsim campaign SCENARIO --runs N [--seed0 S]``: the seed sampler, run i with noise seed
  S + i on the nominal vehicle;
- ``auvsim campaign SPEC.toml``: a campaign spec (its own sampler, runs and duration; see
  ``auvsim/scenarios/campaign_spec.py``).
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

from auvsim.cli.arguments import interrupt_status, interrupted_how, positive_float, positive_int
from auvsim.errors import ConfigError
from auvsim.physics.vehicle import DEFAULT_MODEL

#: Runs of a seed campaign when ``--runs`` is not given.
DEFAULT_RUNS = 20
#: Vehicles per chunk of a seed campaign when ``--chunk-size`` is not given.
DEFAULT_SEED_CHUNK = 10

#: The seed form's options (a spec sets its own): flag -> (type, help); absent unless given.
SEED_OPTIONS = {
    "--runs": (
        positive_int,
        f"seed campaign: number of seeds, >= 1 (default: {DEFAULT_RUNS}; a spec sets its own)",
    ),
    "--seed0": (int, "seed campaign: noise seed of the first run (default: 0)"),
    "--duration": (
        positive_float,
        "seed campaign: simulated time per run [s] (default: the scenario's)",
    ),
    "--chunk-size": (
        positive_int,
        f"seed campaign: runs per chunk, one batch or task (default: {DEFAULT_SEED_CHUNK})",
    ),
}


def _key(flag: str) -> str:
    """The ``args`` attribute of ``flag`` (``--chunk-size`` -> ``chunk_size``)."""
    return flag.removeprefix("--").replace("-", "_")


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "campaign",
        help="Monte Carlo: a steering scenario over seeds, or a campaign spec over sampled "
        "parameters",
        description="Runs a steering scenario many times and writes one row per run and "
        "their statistics to --out/NAME. With a scenario (name or TOML path) run i differs "
        "only by its noise seed, --seed0 + i (--runs N of them); with a campaign spec (TOML "
        "with design, runs and [parameters]; see auvsim/scenarios/campaigns/robustness.toml) "
        "the runs are the spec's: seeds, a Latin hypercube, a grid or listed values of plant "
        "coefficients, added masses, speed, current, start and controller setting. Runs go "
        "in chunks, a batch of vehicles per MuJoCo step for the nhsf and linear laws, single "
        "runs for afpid; finished chunks are kept, so running the same command again "
        "resumes a stopped campaign (Ctrl-C keeps them and prints the command).",
    )
    parser.add_argument(
        "scenario",
        help="steering scenario name or TOML path (a seed campaign), or a campaign spec TOML",
    )
    for flag, (kind, text) in SEED_OPTIONS.items():
        parser.add_argument(flag, type=kind, default=argparse.SUPPRESS, help=text)
    parser.add_argument(
        "--engine",
        choices=("serial", "process", "dask"),
        default="process",
        help="where chunks run: this process, a local process pool, or a Dask cluster",
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=2,
        help="worker processes of the local pool or the embedded Dask cluster",
    )
    parser.add_argument(
        "--address",
        default=argparse.SUPPRESS,
        help="Dask scheduler instead of an embedded cluster, e.g. tcp://10.0.0.5:8786 "
        "(--engine dask only)",
    )
    parser.add_argument(
        "--format",
        choices=("parquet", "csv"),
        default="parquet",
        dest="results_format",
        help="format of the results table (CSV leaves out the yaw-error traces)",
    )
    parser.add_argument("--out", type=Path, default=Path("campaigns"), help="output directory")
    parser.add_argument("--model", type=Path, default=DEFAULT_MODEL, help="MJCF model file")
    parser.set_defaults(func=_run)


def _resume_command(args) -> str:
    """The command line that resumes this campaign."""
    words = ["auvsim", "campaign", args.scenario]
    for flag in [*SEED_OPTIONS, "--address"]:
        key = _key(flag)
        if hasattr(args, key):
            words += [flag, str(getattr(args, key))]
    words += ["--engine", args.engine, "--workers", str(args.workers), "--out", str(args.out)]
    if args.results_format != "parquet":
        words += ["--format", args.results_format]
    if Path(args.model) != Path(DEFAULT_MODEL):
        words += ["--model", str(args.model)]
    return shlex.join(words)


def _spec_of(args):
    """``(CampaignSpec, output directory)`` of either form."""
    from auvsim.scenarios.campaign_spec import (
        is_campaign_spec,
        load_campaign_spec,
        seed_campaign_spec,
    )

    if is_campaign_spec(args.scenario):
        for flag in SEED_OPTIONS:
            if hasattr(args, _key(flag)):
                raise ConfigError(
                    f"{flag}: a campaign spec sets it ({args.scenario}); edit the spec"
                )
        spec, _ = load_campaign_spec(args.scenario)
        return spec, args.out / Path(args.scenario).stem
    spec, scenario = seed_campaign_spec(
        args.scenario,
        getattr(args, "runs", DEFAULT_RUNS),
        seed0=getattr(args, "seed0", 0),
        duration_s=getattr(args, "duration", None),
        chunk_size=getattr(args, "chunk_size", DEFAULT_SEED_CHUNK),
    )
    return spec, args.out / scenario.name


def _run(args) -> int:
    from auvsim.experiments.campaign import (
        CampaignInterrupted,
        done_chunks,
        format_summary,
        run_campaign,
    )

    spec, out = _spec_of(args)
    start = time.perf_counter()
    fresh = not out.exists()
    try:
        path = run_campaign(
            spec, out, engine=args.engine, workers=args.workers,
            address=getattr(args, "address", None), model_path=args.model, progress=True,
            results_format=args.results_format,
        )  # fmt: skip
    except CampaignInterrupted as stop:
        print(f"\rauvsim campaign: {interrupted_how(stop)}; {stop}; resume with: "
              f"{_resume_command(args)}", file=sys.stderr)  # fmt: skip
        return interrupt_status(stop)
    except BaseException:
        if fresh and out.is_dir() and not done_chunks(out):
            _remove_empty_campaign(out)  # nothing was run: nothing to resume, nothing kept
        raise
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    print(f"{Path(args.scenario).name}: {spec.runs} runs ({spec.design}) on {args.engine} in "
          f"{time.perf_counter() - start:.1f} s")  # fmt: skip
    print(format_summary(summary))
    print(f"  results {path}")
    return 0


def _remove_empty_campaign(out: Path) -> None:
    """Remove a campaign directory this command created and no chunk finished in: its
    ``campaign.json`` and empty ``parts/`` (anything else found there is kept)."""
    (out / "campaign.json").unlink(missing_ok=True)
    for directory in (out / "parts", out):
        try:
            directory.rmdir()
        except OSError:  # not empty or gone: keep what is there
            return
