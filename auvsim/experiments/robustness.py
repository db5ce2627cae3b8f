"""Robustness campaigns: a spec's sampled runs, N vehicles per step, resumable Parquet results.

The runs of a spec (:func:`auvsim.scenarios.campaign.sample`) are cut into fixed chunks of
``chunk_size`` consecutive runs; a chunk is one batch of vehicles
(:func:`auvsim.runs.fleet.run_fleet`) and one task. Each finished chunk is written as
``OUT/parts/chunk-NNNNN.parquet`` (atomically: written aside, then renamed), so a killed
campaign loses at most the chunks in flight; restarted with the same spec and ``OUT`` it
runs only the missing chunks. When all are there they are joined, in run order, into
``OUT/results.parquet`` (one row per run), ``OUT/summary.json`` (statistics, failure rate,
Spearman sensitivity of each metric to each parameter) and the figures
``histograms.png``, ``envelope.png`` and ``sensitivity.png``. Each row also holds the
run's yaw error every :data:`TRACE_PERIOD_S` (``yaw_error_trace_rad``) for envelopes.

A chunk's results depend only on its runs (the vehicles of a batch are independent and a
chunk always holds the same runs), so serial, resumed and Dask campaigns give identical
tables.

Engines: ``serial`` (this process), ``process`` (a local pool of worker processes) and
``dask`` (chunks as tasks on an embedded
``LocalCluster`` on 127.0.0.1, or the scheduler at ``address``). A worker lost mid-task has
its chunk re-run by the scheduler.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from auvsim.errors import ConfigError
from auvsim.experiments.dask_engine import dask_client
from auvsim.runs.fleet import METRICS, VehicleSetup, run_fleet
from auvsim.scenarios.campaign import (
    CampaignSpec,
    parse_campaign_spec,
    plant_params,
    sample,
)

ENGINES = ("serial", "process", "dask")
#: Sample period of each run's yaw-error trace in the results (for the envelope figure) [s].
TRACE_PERIOD_S = 1.0
_CACHE: dict = {}  # per process: spec digest -> (spec, scenario, rows); model -> Vehicle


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
    """The law for one controller setting, designed on the nominal model at the scenario's
    speed (the robustness question: the plant varies, the design does not)."""
    from dataclasses import replace

    from auvsim.runs.controllers import controllers_for

    key = ("law", id(vehicle), scenario.controller.kind, order, wsu, gamma,
           scenario.run.speed_m_s, scenario.controller.fin_limit_deg)  # fmt: skip
    if key not in _CACHE:
        config = replace(scenario.controller, order=order, wsu=wsu, gamma=gamma)
        _CACHE[key] = controllers_for(
            config, vehicle.params, scenario.run.speed_m_s, follows_path=False, depth=False
        )[0]
    return _CACHE[key]


def setups_for(rows: list[dict], scenario, vehicle, source: str = "campaign"):
    """A :class:`VehicleSetup` per sampled row."""
    c = scenario.controller
    setups = []
    for row in rows:
        speed = float(row.get("speed_m_s", scenario.run.speed_m_s))
        current = float(row.get("current_speed_m_s", 0.0))
        heading = math.radians(float(row.get("current_direction_deg", 0.0)))
        wsu = float(row.get("wsu", c.wsu))
        law = _controller(scenario, vehicle, int(row.get("order", c.order)), wsu,
                          float(row.get("gamma", c.gamma)))  # fmt: skip
        setups.append(
            VehicleSetup(
                params=plant_params(row, vehicle.params, source),
                controller=law,
                noise_seed=int(row["noise_seed"]),
                speed_m_s=speed,
                current_ned_m_s=(current * math.cos(heading), current * math.sin(heading), 0.0),
                position_ned_m=(
                    row.get("initial_north_m", 0.0),
                    row.get("initial_east_m", 0.0),
                    0.0,
                ),  # fmt: skip
                yaw_rad=math.radians(float(row.get("initial_yaw_deg", 0.0))),
                wsu=wsu,
            )
        )
    return setups


def run_chunk(spec_text: str, source: str, base_dir: str | None, chunk: int,
              model_path: str | None = None) -> list[dict]:  # fmt: skip
    """Results of chunk ``chunk`` of a spec: one dict per run (parameters + metrics).

    Takes the spec as text so that a Dask worker on another machine needs no file.
    """
    spec, scenario, rows = _prepared(spec_text, source, base_dir)
    size = spec.chunk_size
    mine = rows[chunk * size : (chunk + 1) * size]
    if not mine:
        raise ConfigError(f"chunk {chunk}: out of range for {spec.runs} runs of {size}")
    vehicle = _vehicle(model_path)
    every = max(1, round(TRACE_PERIOD_S / scenario.run.control_period_s))
    result = run_fleet(setups_for(mine, scenario, vehicle, source), scenario, vehicle,
                       trace_every=every)  # fmt: skip
    traces = result.extra["trace_yaw_error_rad"]
    out = []
    for j, row in enumerate(mine):
        values = {name: result.metrics[name][j].item() for name in METRICS}
        out.append({**row, **values, "yaw_error_trace_rad": traces[j].tolist()})
    return out


# ------------------------------------------------------------------------------ storage


def _schema(spec: CampaignSpec):
    import pyarrow as pa

    from auvsim.scenarios.campaign import INTEGER_PARAMETERS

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
    partial = path.with_suffix(".partial")
    pq.write_table(table, partial)
    partial.replace(path)  # atomic: a part on disk is always complete


def _check_out_dir(out_dir: Path, spec: CampaignSpec) -> None:
    meta = out_dir / "campaign.json"
    if meta.exists():
        stored = json.loads(meta.read_text(encoding="utf-8"))
        if stored.get("digest") != spec.digest:
            raise ConfigError(
                f"{out_dir}: holds a campaign of another spec ({stored.get('source')}); "
                "use another --out or delete it to start over"
            )
    else:
        out_dir.mkdir(parents=True, exist_ok=True)
        body = {"source": spec.source, "digest": spec.digest, "runs": spec.runs,
                "chunk_size": spec.chunk_size, "spec": spec.text}  # fmt: skip
        meta.write_text(json.dumps(body, indent=1), encoding="utf-8")


def done_chunks(out_dir: Path) -> set[int]:
    """Chunks whose part file exists (complete by construction)."""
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


def run_robustness(
    spec: CampaignSpec,
    out_dir: str | Path,
    *,
    engine: str = "serial",
    workers: int = 2,
    address: str | None = None,
    model_path: str | Path | None = None,
    progress: bool | object = False,
    stop_after_chunks: int | None = None,
    connect_timeout_s: float = 10.0,
) -> Path | None:
    """Run (or resume) a campaign into ``out_dir``; returns ``results.parquet`` when done.

    Parameters
    ----------
    spec : CampaignSpec
        From :func:`auvsim.scenarios.campaign.load_campaign_spec`.
    out_dir : path
        Holds ``campaign.json``, ``parts/`` and at the end ``results.parquet`` and
        ``summary.json``. Re-running with the same spec resumes; another spec is refused.
    engine : {"serial", "process", "dask"}
    workers : int
        Worker processes of the local pool or the embedded Dask cluster.
    address : str, optional
        Dask scheduler (``tcp://HOST:PORT``) instead of an embedded cluster.
    progress : bool or callable
        True: a progress line on stderr; a callable gets ``progress(done_runs)``.
    stop_after_chunks : int, optional
        Serial engine: stop after this many new chunks (returns None), as a kill would.
    """
    if engine not in ENGINES:
        raise ConfigError(f"campaign engine = {engine!r}: expected one of {', '.join(ENGINES)}")
    if address is not None and engine != "dask":
        raise ConfigError(f"campaign address = {address!r}: only the dask engine takes one")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"campaign workers = {workers!r}: expected an integer >= 1")
    out_dir = Path(out_dir)
    _check_out_dir(out_dir, spec)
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
    base_dir = str(Path(spec.source).parent) if spec.source != "<string>" else None
    args = (spec.text, spec.source, base_dir)
    model = None if model_path is None else str(model_path)

    def finished(c: int, rows: list[dict]) -> None:
        nonlocal done_runs
        _write_part(out_dir / "parts" / f"chunk-{c:05d}.parquet", rows, schema)
        done_runs += len(rows)
        if report:
            report(done_runs)

    if engine == "serial":
        for count, c in enumerate(todo):
            if stop_after_chunks is not None and count >= stop_after_chunks:
                return None
            finished(c, run_chunk(*args, c, model))
    elif engine == "process" and todo:
        from concurrent.futures import ProcessPoolExecutor, as_completed
        from multiprocessing import get_context

        with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
            futures = {pool.submit(run_chunk, *args, c, model): c for c in todo}
            for future in as_completed(futures):
                finished(futures[future], future.result())
    elif todo:
        _dask_chunks(args, todo, model, workers, address, finished, connect_timeout_s)
    return _join(out_dir, n_chunks, spec, schema)


def _dask_chunks(args, todo, model, workers, address, finished, timeout_s) -> None:
    from distributed import as_completed

    # Keys name the spec's content: a chunk of the same spec is the same result.
    prefix = f"auvsim-chunk-{hashlib.sha256(args[0].encode()).hexdigest()[:12]}"
    with dask_client(workers, address, timeout_s) as client:
        futures = {
            client.submit(run_chunk, *args, c, model, key=f"{prefix}-{c}", pure=False, retries=2): c
            for c in todo
        }
        for future in as_completed(futures):
            finished(futures[future], future.result())


def _join(out_dir: Path, n_chunks: int, spec: CampaignSpec, schema) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    parts = [pq.read_table(out_dir / "parts" / f"chunk-{c:05d}.parquet") for c in range(n_chunks)]
    table = pa.concat_tables(parts).cast(schema)
    runs = table.column("run").to_pylist()
    if runs != list(range(spec.runs)):
        raise ConfigError(f"{out_dir}: parts hold runs {runs[:5]}...; expected 0..{spec.runs - 1}")
    path = out_dir / "results.parquet"
    partial = path.with_suffix(".partial")
    pq.write_table(table, partial)
    partial.replace(path)
    rows = table.to_pylist()
    summary = summarise(rows)
    varied = [n for n in spec.names if n != "noise_seed"]
    summary["sensitivity_spearman"] = sensitivity(rows, varied)
    write_figures(rows, varied, out_dir)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=1), encoding="utf-8")
    return path


# ------------------------------------------------------------------------------ summary

SUMMARY_METRICS = ("yaw_mse_rad2", "rudder_max_deg", "saturation_time_s", "settling_time_s",
                   "attenuation_max")  # fmt: skip


def wilson_interval(failures: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion (valid also for 0 or n failures)."""
    if n == 0:
        return (math.nan, math.nan)
    p = failures / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def sensitivity(rows: list[dict], parameters) -> dict[str, dict[str, float]]:
    """Spearman rank correlation of each varied parameter with each metric, over the runs
    that did not diverge (NaN where a column is constant)."""
    from scipy import stats

    alive = [r for r in rows if not r["diverged"]]
    out = {}
    for name in parameters:
        x = np.array([r[name] for r in alive], dtype=float)
        out[name] = {}
        for metric in SUMMARY_METRICS:
            y = np.array([r[metric] for r in alive], dtype=float)
            ok = np.isfinite(x) & np.isfinite(y)
            if ok.sum() < 3 or np.ptp(x[ok]) == 0 or np.ptp(y[ok]) == 0:
                out[name][metric] = math.nan
                continue
            out[name][metric] = float(stats.spearmanr(x[ok], y[ok]).statistic)
    return out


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
        with np.errstate(all="ignore"):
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
    """Failure rate (Wilson 95 % interval) and, per metric over the runs that did not
    diverge: n, mean with its Student-t 95 % interval, std, median, 5th/95th percentiles,
    min, max. Infinite values (a step that never settled) count in ``n_infinite``."""
    from scipy import stats

    n = len(rows)
    failures = sum(bool(r["diverged"]) for r in rows)
    out = {
        "runs": n,
        "diverged": failures,
        "failure_rate": failures / n if n else math.nan,
        "failure_rate_ci95": wilson_interval(failures, n),
        "metrics": {},
    }
    for name in SUMMARY_METRICS:
        x = np.array([r[name] for r in rows if not r["diverged"]], dtype=float)
        infinite = int(np.isinf(x).sum())
        x = x[np.isfinite(x)]
        entry = {"n": int(x.size), "n_infinite": infinite}
        if x.size:
            mean = float(x.mean())
            std = float(x.std(ddof=1)) if x.size > 1 else 0.0
            half = math.nan
            if x.size > 1:
                half = float(stats.t.ppf(0.975, x.size - 1) * std / math.sqrt(x.size))
            entry.update(
                mean=mean, mean_ci95=(mean - half, mean + half), std=std,
                median=float(np.median(x)), p05=float(np.percentile(x, 5)),
                p95=float(np.percentile(x, 95)), min=float(x.min()), max=float(x.max()),
            )  # fmt: skip
        out["metrics"][name] = entry
    return out


def format_summary(summary: dict) -> str:
    lo, hi = summary["failure_rate_ci95"]
    lines = [
        f"{summary['runs']} runs, {summary['diverged']} diverged: failure rate "
        f"{summary['failure_rate']:.3g} (95 % Wilson [{lo:.3g}, {hi:.3g}])"
    ]
    for name, s in summary["metrics"].items():
        if not s["n"]:
            lines.append(f"  {name:18s} no finite values")
            continue
        a, b = s["mean_ci95"]
        lines.append(
            f"  {name:18s} mean {s['mean']:.4g} [{a:.4g}, {b:.4g}] (95 % t), median "
            f"{s['median']:.4g}, 5-95 % [{s['p05']:.4g}, {s['p95']:.4g}]"
            + (f", {s['n_infinite']} never settled" if s["n_infinite"] else "")
        )
    return "\n".join(lines)
