"""Monte Carlo campaigns: one steering scenario over many noise seeds, on a pool of workers.

Each run is independent (its own simulator, its own seeded noise streams), so a campaign is
a map of :func:`run_one` over seeds. Engines:

- ``serial``: in this process (debugging, tiny campaigns);
- ``process``: a local pool of worker processes (``concurrent.futures``, spawn start);
- ``dask``: a Dask distributed cluster: an embedded ``LocalCluster`` on 127.0.0.1 by default,
  or the scheduler at ``address`` (``tcp://HOST:8786``) when one machine is not enough —
  start it with ``dask scheduler`` and ``dask worker tcp://HOST:8786`` on each machine
  (every worker needs auvsim installed).

The result for a seed does not depend on the engine or the worker (tests check it).
"""

from __future__ import annotations

import csv
import json
import math
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path

import numpy as np
from scipy.stats import t as student_t

from auvsim.errors import ConfigError, SimulationDiverged
from auvsim.experiments import analysis
from auvsim.experiments.dask_engine import dask_client
from auvsim.scenarios.scenario import Scenario

ENGINES = ("serial", "process", "dask")
METRICS = ("yaw_mse_rad2", "rudder_p99_deg", "rudder_max_deg", "attenuation_max")
_VEHICLES: dict = {}  # per worker process: model path -> Vehicle


def run_one(scenario: Scenario, seed: int, model_path: str | None = None) -> dict:
    """One run of the campaign: the metrics of ``scenario`` with noise ``seed``.

    A diverging run is a result too (``outcome`` says so, metrics are NaN), not an error.
    """
    from auvsim.experiments import steering as experiments
    from auvsim.physics.vehicle import DEFAULT_MODEL, load_vehicle
    from auvsim.runs.scenario_run import run_scenario

    key = str(model_path or DEFAULT_MODEL)
    if key not in _VEHICLES:
        _VEHICLES[key] = load_vehicle(key)
    start = time.perf_counter()
    out = {"seed": int(seed), "outcome": "completed"}
    try:
        record = run_scenario(scenario, seed=seed, vehicle=_VEHICLES[key])
    except SimulationDiverged as exc:
        out.update(
            outcome=f"diverged at t = {exc.time_s:.1f} s", **dict.fromkeys(METRICS, math.nan)
        )
        out["wall_s"] = time.perf_counter() - start
        return out
    peak, p99 = analysis.rudder_amplitude(record["rudder_rad"])
    ratio = experiments.attenuation(record, scenario.controller.wsu)
    out.update(
        yaw_mse_rad2=analysis.yaw_mse(record["yaw_rad"], record["yaw_desired_rad"]),
        rudder_p99_deg=math.degrees(p99),
        rudder_max_deg=math.degrees(peak),
        attenuation_max=float(np.nanmax(ratio)),
        wall_s=time.perf_counter() - start,
    )
    return out


@dataclass(frozen=True)
class Campaign:
    """Per-seed results and their statistics."""

    scenario: str
    engine: str
    runs: list[dict]
    wall_s: float

    def statistics(self) -> dict[str, dict[str, float]]:
        """Per metric over the completed runs: mean, std, min, max and the half-width of
        the 95 % confidence interval of the mean, Student t with n - 1 degrees of freedom
        (``t_0.975(n-1) std / sqrt(n)``; NaN for a single run)."""
        done = [r for r in self.runs if r["outcome"] == "completed"]
        stats = {}
        for name in METRICS:
            x = np.array([r[name] for r in done], dtype=float)
            if x.size == 0:
                stats[name] = dict.fromkeys(("mean", "std", "min", "max", "ci95"), math.nan)
                continue
            std = float(x.std(ddof=1)) if x.size > 1 else math.nan
            t975 = float(student_t.ppf(0.975, x.size - 1)) if x.size > 1 else math.nan
            stats[name] = {
                "mean": float(x.mean()), "std": std, "min": float(x.min()),
                "max": float(x.max()), "ci95": t975 * std / math.sqrt(x.size),
            }  # fmt: skip
        return stats

    def save(self, out_dir: str | Path) -> Path:
        """``campaign.json`` (everything) and ``campaign.csv`` (one row per seed)."""
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        body = {"scenario": self.scenario, "engine": self.engine, "wall_s": self.wall_s,
                "statistics": self.statistics(), "runs": self.runs}  # fmt: skip
        (out_dir / "campaign.json").write_text(json.dumps(body, indent=1), encoding="utf-8")
        columns = ("seed", "outcome", *METRICS, "wall_s")
        with open(out_dir / "campaign.csv", "w", newline="", encoding="utf-8") as fh:
            writer = csv.DictWriter(fh, columns, extrasaction="ignore")
            writer.writeheader()
            writer.writerows(self.runs)
        return out_dir / "campaign.json"


def run_campaign(
    scenario: Scenario,
    seeds,
    *,
    engine: str = "process",
    workers: int = 2,
    address: str | None = None,
    model_path: str | Path | None = None,
    progress=None,
    connect_timeout_s: float = 10.0,
) -> Campaign:
    """Run ``scenario`` once per seed on ``engine`` and collect the metrics.

    Parameters
    ----------
    scenario : Scenario
        A steering scenario (:func:`auvsim.scenarios.scenario.load_scenario`).
    seeds : iterable of int
        Noise seeds, one run each (at least one).
    engine : {"serial", "process", "dask"}
    workers : int
        Worker processes of the local pool or the embedded Dask cluster (>= 1).
    address : str, optional
        Dask scheduler to use instead of an embedded cluster (engine "dask" only).
    model_path : path, optional
        MJCF file (default ``model/infante.xml``); must be readable by every worker.
    progress : callable, optional
        ``progress(done, total)`` after each finished run.
    connect_timeout_s : float
        How long to wait for the Dask scheduler at ``address`` [s].
    """
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ConfigError("campaign: expected at least one seed (--runs >= 1)")
    if engine not in ENGINES:
        raise ConfigError(f"campaign engine = {engine!r}: expected one of {', '.join(ENGINES)}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"campaign workers = {workers!r}: expected an integer >= 1")
    if address is not None and engine != "dask":
        raise ConfigError(f"campaign address = {address!r}: only the dask engine takes one")
    model = None if model_path is None else str(model_path)
    start = time.perf_counter()
    if engine == "serial":
        runs = []
        for i, seed in enumerate(seeds):
            runs.append(run_one(scenario, seed, model))
            if progress:
                progress(i + 1, len(seeds))
    elif engine == "process":
        with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
            futures = [pool.submit(run_one, scenario, seed, model) for seed in seeds]
            runs = []
            for i, future in enumerate(futures):
                runs.append(future.result())
                if progress:
                    progress(i + 1, len(seeds))
    else:
        runs = _dask_map(scenario, seeds, model, workers, address, progress, connect_timeout_s)
    return Campaign(scenario.name, engine, runs, time.perf_counter() - start)


def _dask_map(scenario, seeds, model, workers, address, progress, timeout_s) -> list[dict]:
    from distributed import as_completed

    with dask_client(workers, address, timeout_s) as client:
        futures = client.map(run_one, [scenario] * len(seeds), seeds, [model] * len(seeds),
                             pure=False)  # fmt: skip
        for i, _ in enumerate(as_completed(futures)):
            if progress:
                progress(i + 1, len(seeds))
        return client.gather(futures)
