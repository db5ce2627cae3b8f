"""Campaigns: a steering scenario plus a sampler, run in chunks, resumable, on any engine.

A campaign (:class:`auvsim.scenarios.campaign_spec.CampaignSpec`) is a scenario and a sampler
of its runs (seeds, Latin hypercube, grid, listed values); ``auvsim campaign SCENARIO --runs
N`` is the seed sampler (:func:`auvsim.scenarios.campaign_spec.seed_campaign_spec`), ``auvsim
campaign SPEC.toml`` any other. The sampled rows (:func:`auvsim.scenarios.campaign_spec.sample`)
are cut into fixed chunks of ``chunk_size`` consecutive runs. A chunk is one task:

- a **batch of vehicles** in one fleet run (:func:`auvsim.runs.fleet.run_fleet`) when the
  controller batches (the stateless ``nhsf`` and ``linear`` laws);
- **single runs** (:func:`auvsim.runs.compose.run_scenario`) otherwise (``afpid``,
  whose fuzzy adaptation has state, and an ``nhsf`` law with integral action or the servo
  in its model, which keep their integral and fin estimate).

Either way each run gets the inputs of its row (:func:`auvsim.scenarios.campaign_spec.run_inputs`)
and the metrics of :mod:`auvsim.runs.metrics` (incremental in the fleet, on the record for a
single run; the same definitions). The law is designed on the nominal model at the
scenario's speed, once per controller setting (the robustness question: the plant varies,
the design does not).

``OUT/campaign.json`` records the spec, its digest and the run's physics step, control
period and duration (the spec's ``timestep_s`` and ``duration_s`` or the scenario's
``[run]``); ``OUT`` holding another spec, or the same at another step, is refused.
Each finished chunk is written as ``OUT/parts/chunk-NNNNN.parquet`` (atomically: written
aside, then renamed), in whatever order the engine finishes them; a stopped campaign
(Ctrl-C: :class:`CampaignInterrupted`, or a kill) keeps every finished chunk, and run again
with the same spec and ``OUT`` it runs only the missing ones, wherever they are. When all
are there they are joined, in run order, into ``OUT/results.parquet`` (or
``results.csv``), one row per run: ``run``, ``noise_seed``, the sampled parameters,
:data:`auvsim.runs.metrics.METRICS` and the yaw error every :data:`TRACE_PERIOD_S`
(``yaw_error_trace_rad``, Parquet only); ``OUT/summary.json`` (statistics of
:mod:`auvsim.experiments.statistics`: failure rate, per metric mean with its t interval,
Spearman sensitivity to each parameter; ``"timing"``: the step, period and duration run)
and the figures ``histograms.png``, ``envelope.png`` and ``sensitivity.png``.

A chunk's results depend only on its runs (the vehicles of a batch are independent and a
chunk always holds the same runs), so serial, process, resumed and Dask campaigns give
identical tables.

Engines: ``serial`` (this process), ``process`` (a local pool of worker processes, spawn
start) and ``dask`` (chunks as tasks on an embedded ``LocalCluster`` on 127.0.0.1, or the
scheduler at ``address``: ``dask scheduler`` on one host, ``dask worker tcp://HOST:8786``
on each, auvsim installed on all). A Dask worker lost mid-task has its chunk re-run.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import signal
import sys
import time
import warnings
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np

from auvsim.errors import ConfigError, SimulationDiverged
from auvsim.experiments import statistics
from auvsim.experiments.dask_engine import dask_client, sigint_ignored
from auvsim.runs.metrics import METRICS, VALUE_METRICS, steering_metrics
from auvsim.scenarios.campaign_spec import (
    INTEGER_PARAMETERS,
    CampaignSpec,
    parse_campaign_spec,
    run_inputs,
    sample,
)
from auvsim.scenarios.faults_table import FAULT_PARAMETERS

ENGINES = ("serial", "process", "dask")
#: Formats of the joined results table.
FORMATS = ("parquet", "csv")
#: Controller kinds whose law the fleet evaluates for a batch (stateless polynomials).
BATCHED_KINDS = ("nhsf", "linear")
#: Sample period of each run's yaw-error trace in the results (for the envelope figure) [s].
TRACE_PERIOD_S = 1.0
#: Settling band of each reference step, a fraction of the step [-].
SETTLE_BAND_FRACTION = 0.05
#: Metrics of the summary and the figures.
SUMMARY_METRICS = VALUE_METRICS
#: Summary metrics that cannot be negative (an MSE, |rudder| percentiles, times, R_a): their
#: mean's interval is the log-scale one (:func:`auvsim.experiments.statistics.describe`).
NON_NEGATIVE_METRICS = frozenset(
    ("yaw_mse_rad2", "rudder_max_deg", "rudder_p99_deg", "saturation_time_s",
     "settling_time_s", "attenuation_max")
)  # fmt: skip
_CACHE: dict = {}  # per process: spec -> (spec, scenario, rows); model -> Vehicle; laws
_DESIGNS = [0]  # laws designed by this process (each a synthesis, or a disk-cache lookup)


def designs_made() -> int:
    """Laws this process has designed so far (:func:`auvsim.runs.controller_factory.controllers_for`
    calls; each is an NHSF synthesis or its disk-cache lookup).

    A worker (pool process or Dask worker) keeps its designs in a module-level memo keyed by
    the controller setting, so over a campaign this grows by one per setting and worker, not
    per chunk; ``client.run(designs_made)`` reads it on every Dask worker.
    """
    return _DESIGNS[0]


class CampaignInterrupted(KeyboardInterrupt):
    """Ctrl-C during a campaign; the finished chunks are on disk.

    Attributes
    ----------
    out_dir : pathlib.Path
        The campaign's directory (run again with the same spec and ``out_dir`` to resume).
    chunks_done, chunks_total : int
        Chunks on disk, chunks of the campaign.
    """

    def __init__(self, out_dir: Path, chunks_done: int, chunks_total: int):
        self.out_dir, self.chunks_done, self.chunks_total = out_dir, chunks_done, chunks_total
        super().__init__(f"{chunks_done} of {chunks_total} chunks kept in {out_dir}")


# ------------------------------------------------------------------------------ one chunk


def _prepared(spec_text: str, source: str, base_dir: str | None):
    key = ("spec", spec_text, source, base_dir)
    if key not in _CACHE:
        spec, scenario = parse_campaign_spec(
            spec_text, source, Path(base_dir) if base_dir else None
        )
        _CACHE[key] = (spec, scenario, sample(spec))
    return _CACHE[key]


def _vehicle(model_path: str | None):
    from auvsim.physics.vehicle import DEFAULT_MODEL, load_vehicle

    key = ("vehicle", str(model_path or DEFAULT_MODEL))
    if key not in _CACHE:
        _CACHE[key] = load_vehicle(key[1])
    return _CACHE[key]


def _controller(scenario, vehicle, order: int, wsu: float, gamma: float):
    """The law of one controller setting, designed on the nominal model at the scenario's
    speed; cached for the batched (stateless) kinds, new for every run otherwise."""
    from auvsim.runs.controller_factory import controllers_for

    config = replace(scenario.controller, order=order, wsu=wsu, gamma=gamma)

    def design():
        _DESIGNS[0] += 1
        return controllers_for(
            config,
            vehicle.params,
            scenario.run.speed_m_s,
            follows_path=False,
            depth=False,
            scenario=scenario,
        )[0]

    if config.kind not in BATCHED_KINDS or config.stateful:
        return design()
    key = ("law", id(vehicle), config.kind, order, wsu, gamma, scenario.run.speed_m_s,
           config.fin_limit_deg)  # fmt: skip
    if key not in _CACHE:
        _CACHE[key] = design()
    return _CACHE[key]


def setups_for(rows: list[dict], scenario, vehicle, source: str = "campaign"):
    """A :class:`auvsim.runs.fleet.VehicleSetup` per sampled row (batched kinds)."""
    from auvsim.runs.fleet import VehicleSetup, fleet_ocean

    setups = []
    for row in rows:
        given = run_inputs(row, scenario, vehicle.params, source)
        setups.append(
            VehicleSetup(
                params=given.params,
                controller=_controller(scenario, vehicle, given.order, given.wsu, given.gamma),
                noise_seed=given.noise_seed,
                speed_m_s=given.speed_m_s,
                position_ned_m=given.position_ned_m,
                yaw_rad=given.yaw_rad,
                wsu=given.wsu,
                **fleet_ocean(given.ocean),
            )
        )
    return setups


def _batched(rows, scenario, vehicle, source, every) -> list[dict]:
    from auvsim.runs.fleet import run_fleet

    result = run_fleet(setups_for(rows, scenario, vehicle, source), scenario, vehicle,
                       settle_band_fraction=SETTLE_BAND_FRACTION, trace_every=every)  # fmt: skip
    traces = result.extra["trace_yaw_error_rad"]
    return [
        {
            **{name: result.metrics[name][j].item() for name in METRICS},
            "yaw_error_trace_rad": traces[j].tolist(),
        }  # fmt: skip
        for j in range(len(rows))
    ]


def _single(row, scenario, vehicle, source, every) -> dict:
    """One run of a row composed by :func:`auvsim.runs.compose.compose_run` (a diverged
    run has NaN metrics and a NaN trace throughout: its record is not kept)."""
    from auvsim.physics.vehicle import Vehicle
    from auvsim.runs.compose import compose_run
    from auvsim.runs.metrics import yaw_error_rad

    given = run_inputs(row, scenario, vehicle.params, source)
    run = replace(scenario.run, speed_m_s=given.speed_m_s)
    start = replace(scenario.start, position_ned_m=given.position_ned_m,
                    yaw_deg=math.degrees(given.yaw_rad))  # fmt: skip
    config = replace(scenario.controller, order=given.order, wsu=given.wsu, gamma=given.gamma)
    this = replace(
        scenario, run=run, start=start, controller=config, ocean=given.ocean, faults=given.faults
    )
    plant = Vehicle(vehicle.model, given.params, vehicle.path)
    law = _controller(this, vehicle, given.order, given.wsu, given.gamma)
    samples = round(run.duration_s / run.control_period_s) // every + 1  # as the fleet's
    composed = compose_run(this, seed=given.noise_seed, vehicle=plant, controllers=(law, None))
    try:
        record = composed.run()
    except SimulationDiverged as exc:
        out = dict.fromkeys(VALUE_METRICS, math.nan)
        out.update(diverged=True, diverged_at_s=exc.time_s,
                   yaw_error_trace_rad=[math.nan] * samples)  # fmt: skip
        return out
    out = steering_metrics(record, wsu=given.wsu, limit_rad=config.fin_limit_rad,
                           dt_s=run.control_period_s, yaw0_rad=given.yaw_rad,
                           band_fraction=SETTLE_BAND_FRACTION)  # fmt: skip
    trace = yaw_error_rad(record["yaw_rad"], record["yaw_desired_rad"])[::every]
    out.update(diverged=False, diverged_at_s=math.nan, yaw_error_trace_rad=trace.tolist())
    return out


def run_chunk(spec_text: str, source: str, base_dir: str | None, chunk: int,
              model_path: str | None = None) -> list[dict]:  # fmt: skip
    """Results of chunk ``chunk`` of a spec: one dict per run (its row + metrics + trace).

    Takes the spec as text so that a Dask worker on another machine needs no file.
    """
    spec, scenario, rows = _prepared(spec_text, source, base_dir)
    size = spec.chunk_size
    mine = rows[chunk * size : (chunk + 1) * size]
    if not mine:
        raise ConfigError(f"chunk {chunk}: out of range for {spec.runs} runs of {size}")
    return rows_results(mine, scenario, _vehicle(model_path), source)


def rows_results(rows: list[dict], scenario, vehicle, source: str = "campaign") -> list[dict]:
    """Results of sampled ``rows`` on ``scenario`` (one batch or single runs, as a chunk):
    one dict per run, its row + :data:`auvsim.runs.metrics.METRICS` + its yaw-error trace."""
    every = max(1, round(TRACE_PERIOD_S / scenario.run.control_period_s))
    faulty = scenario.faults is not None or any(k in FAULT_PARAMETERS for k in rows[0])
    batched = scenario.controller.kind in BATCHED_KINDS and not scenario.controller.stateful
    if batched and not faulty:  # the fleet has no faults: a faulty run is a single run
        results = _batched(rows, scenario, vehicle, source, every)
    else:
        results = [_single(row, scenario, vehicle, source, every) for row in rows]
    return [{**row, **values} for row, values in zip(rows, results, strict=True)]


def _chunk_task(args: tuple, chunk: int) -> tuple[int, list[dict]]:
    """``(chunk, rows)``: :func:`run_chunk` for a pool (picklable through ``partial``)."""
    spec_text, source, base_dir, model_path = args
    return chunk, run_chunk(spec_text, source, base_dir, chunk, model_path)


def _ignore_sigint() -> None:
    """Pool workers leave Ctrl-C to the parent, which stops them (no worker tracebacks)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


# ------------------------------------------------------------------------------ storage


def _schema(spec: CampaignSpec):
    import pyarrow as pa

    fields = [pa.field("run", pa.int64()), pa.field("noise_seed", pa.int64())]
    for name in spec.names:
        if name == "noise_seed":
            continue
        fields.append(pa.field(name, pa.int64() if name in INTEGER_PARAMETERS else pa.float64()))
    for name in METRICS:
        fields.append(pa.field(name, pa.bool_() if name == "diverged" else pa.float64()))
    fields.append(pa.field("yaw_error_trace_rad", pa.list_(pa.float64())))
    return pa.schema(fields)


def _write_part(path: Path, rows: list[dict], schema) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pylist(rows, schema=schema)
    partial_path = path.with_suffix(".partial")
    pq.write_table(table, partial_path)
    partial_path.replace(path)  # atomic: a part on disk is always complete


def _check_out_dir(out_dir: Path, spec: CampaignSpec, run) -> None:
    """Refuse an ``out_dir`` that holds another campaign (another digest, or the same spec
    at another physics step); record this one's spec and step in ``campaign.json``."""
    meta = out_dir / "campaign.json"
    if meta.exists():
        stored = json.loads(meta.read_text(encoding="utf-8"))
        step = stored.get("timestep_s")
        if step is not None and step != run.timestep_s:
            raise ConfigError(
                f"{out_dir}: holds a campaign run at timestep_s = {step} s; this spec runs at "
                f"{run.timestep_s} s ({spec.source}: timestep_s, or its scenario's [run]); "
                "use another --out or delete it to start over"
            )
        if stored.get("digest") != spec.digest:
            raise ConfigError(
                f"{out_dir}: holds a campaign of another spec ({stored.get('source')}); "
                "use another --out or delete it to start over"
            )
    else:
        out_dir.mkdir(parents=True, exist_ok=True)
        body = {"source": spec.source, "scenario": spec.scenario, "design": spec.design,
                "digest": spec.digest, "runs": spec.runs, "chunk_size": spec.chunk_size,
                "timestep_s": run.timestep_s, "control_period_s": run.control_period_s,
                "duration_s": run.duration_s, "spec": spec.text}  # fmt: skip
        meta.write_text(json.dumps(body, indent=1), encoding="utf-8")


def done_chunks(out_dir: Path) -> set[int]:
    """Chunks whose part file exists (complete by construction), in any order."""
    parts = Path(out_dir) / "parts"
    return {int(p.stem.split("-")[1]) for p in parts.glob("chunk-*.parquet")}


class Progress:
    """``done/total runs, runs/s, ETA`` on one terminal line (stderr)."""

    def __init__(self, total: int, already: int, stream=None):
        self.total, self.already = total, already
        self.start = time.perf_counter()
        self.stream = stream or sys.stderr

    def __call__(self, done: int) -> None:
        elapsed = time.perf_counter() - self.start
        rate = (done - self.already) / elapsed if elapsed > 0 else 0.0
        eta = (self.total - done) / rate if rate > 0 else math.inf
        end = "\n" if done >= self.total else ""
        print(f"\r{done}/{self.total} runs  {rate:.2f} runs/s  ETA {eta:.0f} s   ", end=end,
              file=self.stream, flush=True)  # fmt: skip


def _check_engine(engine: str, workers, address) -> None:
    """The engine checks, once for every campaign."""
    if engine not in ENGINES:
        raise ConfigError(f"campaign engine = {engine!r}: expected one of {', '.join(ENGINES)}")
    if address is not None and engine != "dask":
        raise ConfigError(f"campaign address = {address!r}: only the dask engine takes one")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"campaign workers = {workers!r}: expected an integer >= 1")


def run_campaign(
    spec: CampaignSpec,
    out_dir: str | Path,
    *,
    engine: str = "serial",
    workers: int = 2,
    address: str | None = None,
    model_path: str | Path | None = None,
    progress: bool | object = False,
    results_format: str = "parquet",
    stop_after_chunks: int | None = None,
    connect_timeout_s: float = 10.0,
    pool=None,
) -> Path | None:
    """Run (or resume) a campaign into ``out_dir``; returns the results table when done.

    Parameters
    ----------
    spec : CampaignSpec
        From :func:`auvsim.scenarios.campaign_spec.load_campaign_spec` or
        :func:`auvsim.scenarios.campaign_spec.seed_campaign_spec`.
    out_dir : path
        Holds ``campaign.json``, ``parts/`` and at the end ``results.parquet`` (or
        ``results.csv``) and ``summary.json``. Re-running with the same spec resumes;
        another spec is refused.
    engine : {"serial", "process", "dask"}
    workers : int
        Worker processes of the local pool or the embedded Dask cluster (>= 1).
    address : str, optional
        Dask scheduler (``tcp://HOST:PORT``) instead of an embedded cluster.
    model_path : path, optional
        MJCF file (default ``model/infante.xml``); must be readable by every worker.
    progress : bool or callable
        True: a progress line on stderr; a callable gets ``progress(done_runs)``.
    results_format : {"parquet", "csv"}
        Format of the joined table (the parts are Parquet; CSV leaves out the traces).
    stop_after_chunks : int, optional
        Serial engine: stop after this many new chunks (returns None), as a kill would.
    connect_timeout_s : float
        How long to wait for the Dask scheduler at ``address`` [s].
    pool : multiprocessing.pool.Pool, optional
        Process engine: run the chunks on this pool (from :func:`process_pool`, kept
        warm between campaigns: its workers keep their designed laws and compiled fleet
        models) instead of a new one of ``workers`` processes. It is left open, or
        terminated if the campaign fails or is interrupted (its chunks in flight stop).

    Raises
    ------
    CampaignInterrupted
        Ctrl-C: the finished chunks are on disk, the ones in flight are dropped.
    """
    _check_engine(engine, workers, address)
    if pool is not None and engine != "process":
        raise ConfigError(f"campaign pool: only the process engine takes one, not {engine!r}")
    if results_format not in FORMATS:
        raise ConfigError(f"results format = {results_format!r}: expected parquet or csv")
    out_dir = Path(out_dir)
    source_path = Path(spec.source)
    base_dir = str(source_path.parent) if source_path.is_file() else None
    run = _prepared(spec.text, spec.source, base_dir)[1].run
    _check_out_dir(out_dir, spec, run)
    (out_dir / "parts").mkdir(exist_ok=True)
    schema = _schema(spec)
    n_chunks = math.ceil(spec.runs / spec.chunk_size)
    have = done_chunks(out_dir)
    todo = [c for c in range(n_chunks) if c not in have]

    def runs_in(c: int) -> int:
        return min(spec.chunk_size, spec.runs - c * spec.chunk_size)

    done_runs = sum(runs_in(c) for c in have)
    report = (
        progress if callable(progress) else Progress(spec.runs, done_runs) if progress else None
    )
    args = (spec.text, spec.source, base_dir, None if model_path is None else str(model_path))

    def finished(c: int, rows: list[dict]) -> None:
        nonlocal done_runs
        done_runs += len(rows)
        if report:  # first, so that a part on disk has always been reported
            report(done_runs)
        _write_part(out_dir / "parts" / f"chunk-{c:05d}.parquet", rows, schema)

    try:
        if engine == "serial":
            for count, c in enumerate(todo):
                if stop_after_chunks is not None and count >= stop_after_chunks:
                    return None
                finished(*_chunk_task(args, c))
        elif engine == "process" and todo:
            _pool_chunks(args, todo, workers, finished, pool)
        elif todo:
            _dask_chunks(args, todo, workers, address, finished, connect_timeout_s)
    except KeyboardInterrupt:
        raise CampaignInterrupted(out_dir, len(done_chunks(out_dir)), n_chunks) from None
    return _join(out_dir, n_chunks, spec, schema, results_format, run)


def process_pool(workers: int):
    """The process engine's pool: ``workers`` spawned processes that leave Ctrl-C to the
    parent. Pass it to :func:`run_campaign` (``pool=``) to keep it between campaigns;
    close it with ``pool.close(); pool.join()`` (a ``with`` block terminates it on exit)."""
    from multiprocessing import get_context

    # ignored while the workers start, so they inherit it from birth: a Ctrl-C while one is
    # still importing (before its initializer) leaves no traceback
    with sigint_ignored():
        return get_context("spawn").Pool(workers, initializer=_ignore_sigint)


def _pool_chunks(args, todo, workers, finished, given=None) -> None:
    pool = given or process_pool(min(workers, len(todo)))
    try:
        for c, rows in pool.imap_unordered(partial(_chunk_task, args), todo):
            finished(c, rows)
    except BaseException:
        pool.terminate()  # Ctrl-C or a failed chunk: stop the others now
        pool.join()
        raise
    if given is None:
        pool.close()
        pool.join()


def _dask_chunks(args, todo, workers, address, finished, timeout_s) -> None:
    from distributed import as_completed

    # Keys name the spec's content: a chunk of the same spec is the same result.
    prefix = f"auvsim-chunk-{hashlib.sha256(args[0].encode()).hexdigest()[:12]}"
    with dask_client(workers, address, timeout_s) as client:
        futures = {
            client.submit(run_chunk, *args[:3], c, args[3], key=f"{prefix}-{c}", pure=False,
                          retries=2): c
            for c in todo
        }  # fmt: skip
        for future in as_completed(futures):
            finished(futures[future], future.result())


def _join(out_dir: Path, n_chunks: int, spec: CampaignSpec, schema, results_format: str,
          run) -> Path:  # fmt: skip
    import pyarrow as pa
    import pyarrow.parquet as pq

    parts = [pq.read_table(out_dir / "parts" / f"chunk-{c:05d}.parquet") for c in range(n_chunks)]
    table = pa.concat_tables(parts).cast(schema)
    runs = table.column("run").to_pylist()
    if runs != list(range(spec.runs)):
        raise ConfigError(f"{out_dir}: parts hold runs {runs[:5]}...; expected 0..{spec.runs - 1}")
    rows = table.to_pylist()
    if results_format == "parquet":
        path = out_dir / "results.parquet"
        partial_path = path.with_suffix(".partial")
        pq.write_table(table, partial_path)
    else:
        path = out_dir / "results.csv"
        partial_path = path.with_suffix(".partial")
        columns = [n for n in table.column_names if n != "yaw_error_trace_rad"]
        with open(partial_path, "w", newline="", encoding="utf-8") as fh:
            writer = csv.DictWriter(fh, columns, extrasaction="ignore")
            writer.writeheader()
            writer.writerows(rows)
    partial_path.replace(path)
    varied = [n for n in spec.names if n != "noise_seed"]
    summary = summarise(rows)
    summary["timing"] = {"timestep_s": run.timestep_s, "control_period_s": run.control_period_s,
                         "duration_s": run.duration_s}  # fmt: skip
    summary["sensitivity_spearman"] = sensitivity(rows, varied)
    write_figures(rows, varied, out_dir)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=1), encoding="utf-8")
    return path


# ------------------------------------------------------------------------------ summary


def sensitivity(rows: list[dict], parameters) -> dict[str, dict[str, float]]:
    """Spearman rank correlation of each varied parameter with each summary metric, over
    the runs that did not diverge (:func:`auvsim.experiments.statistics.spearman_sensitivity`)."""
    alive = [r for r in rows if not r["diverged"]]
    return statistics.spearman_sensitivity(alive, parameters, SUMMARY_METRICS)


def write_figures(rows: list[dict], parameters, out_dir: str | Path) -> list[Path]:
    """``histograms.png`` (each metric over the runs that did not diverge),
    ``envelope.png`` (yaw error over time: median, 5-95 % and min-max over the runs) and
    ``sensitivity.png`` (yaw MSE against each varied parameter, with Spearman's rho)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    alive = [r for r in rows if not r["diverged"]]
    paths = []
    fig, axes = plt.subplots(1, len(SUMMARY_METRICS), figsize=(3.2 * len(SUMMARY_METRICS), 3))
    for ax, name in zip(axes, SUMMARY_METRICS, strict=True):
        x = np.array([r[name] for r in alive], dtype=float)
        x = x[np.isfinite(x)]
        if x.size:
            ax.hist(x, bins=min(30, max(5, x.size // 5)))
        ax.set_title(name, fontsize=9)
    fig.suptitle(f"{len(rows)} runs, {len(rows) - len(alive)} diverged")
    fig.tight_layout()
    paths.append(out_dir / "histograms.png")
    fig.savefig(paths[-1], dpi=90)
    plt.close(fig)
    traces = [r["yaw_error_trace_rad"] for r in rows if r.get("yaw_error_trace_rad")]
    if traces:
        e = np.degrees(np.array(traces, dtype=float))
        t = np.arange(e.shape[1]) * TRACE_PERIOD_S
        with warnings.catch_warnings():  # all-NaN columns: every run diverged by then
            warnings.simplefilter("ignore", RuntimeWarning)
            low, mid, high = np.nanpercentile(e, [5, 50, 95], axis=0)
            lo_all, hi_all = np.nanmin(e, axis=0), np.nanmax(e, axis=0)
        fig, ax = plt.subplots(figsize=(8, 3))
        ax.fill_between(t, lo_all, hi_all, alpha=0.2, label="min-max")
        ax.fill_between(t, low, high, alpha=0.4, label="5-95 %")
        ax.plot(t, mid, lw=1, label="median")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("yaw error [deg]")
        ax.legend(fontsize=8)
        ax.set_title(f"yaw error envelope over {len(traces)} runs", fontsize=9)
        fig.tight_layout()
        paths.append(out_dir / "envelope.png")
        fig.savefig(paths[-1], dpi=90)
        plt.close(fig)
    parameters = list(parameters)
    if parameters:
        rho = sensitivity(rows, parameters)
        cols = min(4, len(parameters))
        nrows = math.ceil(len(parameters) / cols)
        fig, axes = plt.subplots(nrows, cols, figsize=(3.2 * cols, 2.8 * nrows), squeeze=False)
        y = np.array([r["yaw_mse_rad2"] for r in alive], dtype=float)
        for ax, name in zip(axes.flat, parameters):
            ax.plot([r[name] for r in alive], y, ".", ms=3)
            ax.set_title(f"{name}  rho = {rho[name]['yaw_mse_rad2']:.2f}", fontsize=9)
            ax.set_ylabel("yaw MSE [rad²]", fontsize=8)
        for ax in list(axes.flat)[len(parameters) :]:
            ax.set_visible(False)
        fig.tight_layout()
        paths.append(out_dir / "sensitivity.png")
        fig.savefig(paths[-1], dpi=90)
        plt.close(fig)
    return paths


def summarise(rows: list[dict]) -> dict:
    """Runs, completed and diverged runs, the failure rate with its Wilson 95 % interval and,
    per metric over the runs that did not diverge,
    :func:`auvsim.experiments.statistics.describe` (n, mean with its 95 % interval
    ``(lo, hi)``: log-scale t for :data:`NON_NEGATIVE_METRICS`, Student t otherwise, std
    (NaN for one run), median, 5th/95th percentiles, min, max; infinite values, a step that
    never settled, count in ``n_infinite``)."""
    n = len(rows)
    failures = sum(bool(r["diverged"]) for r in rows)
    alive = [r for r in rows if not r["diverged"]]
    return {
        "runs": n,
        "completed": n - failures,
        "diverged": failures,
        "failure_rate": failures / n if n else math.nan,
        "failure_rate_ci95": statistics.wilson_interval(failures, n),
        "metrics": {
            name: statistics.describe(
                [r[name] for r in alive], non_negative=name in NON_NEGATIVE_METRICS
            )
            for name in SUMMARY_METRICS
        },
    }


def format_summary(summary: dict) -> str:
    """The summary as lines of text (what ``auvsim campaign`` prints)."""
    lo, hi = summary["failure_rate_ci95"]
    lines = [
        f"{summary['completed']} of {summary['runs']} runs completed, {summary['diverged']} "
        f"diverged: failure rate {summary['failure_rate']:.3g} (95 % Wilson [{lo:.3g}, {hi:.3g}])"
    ]
    for name, s in summary["metrics"].items():
        if not s["n"]:
            lines.append(f"  {name:18s} no finite values")
            continue
        a, b = s["mean_ci95"]
        lines.append(
            f"  {name:18s} mean {s['mean']:.4g} [{a:.4g}, {b:.4g}] (95 % "
            f"{s['mean_ci95_method']}), median "
            f"{s['median']:.4g}, 5-95 % [{s['p05']:.4g}, {s['p95']:.4g}]"
            + (f", {s['n_infinite']} never settled" if s["n_infinite"] else "")
        )
    return "\n".join(lines)
