"""The paper's path-following experiments (§5.2): runs, Figs 13-15, Table 4.

Three shipped scenarios at u = 2 m/s, Xi = 10 m (``auvsim/scenarios/path_*.toml``):
straight path from (-30, 30), spline from (20, -10) (our coefficients, the paper's
Table 3 is missing; see ``path_spline.toml``), circle of radius 100 m at 30 m depth from
(0, 0, 30). Each is run with every controller kind asked for (default NHSF and AFPID).

Metrics per run: the mean square of the path-frame errors x_b/r, y_b/r, z - z_D over the
whole run (Table 4; the paper does not say over which window, we take the full run,
transient included), and the convergence time: the first time after which the error norm
sqrt(x² + y² + z²) stays below 0.5 m to the end of the run (``None`` if it never does).

The copy of the paper in ``/work/shared/paper`` has the text of §5.2 but not the numbers of
Table 4 (nor Table 3), so the "paper" column holds the text's qualitative claims.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path as FilePath

import numpy as np

from auvsim.experiments.report import Row
from auvsim.physics.simulator import Simulator
from auvsim.runs.controllers import path_controllers
from auvsim.runs.path_following import run_path_scenario
from auvsim.scenarios.path import PathScenario, load_path_scenario
from telemetry.record import RunRecord

#: Shipped scenario of each §5.2 experiment.
PAPER_PATHS = {"straight": "path_straight", "spline": "path_spline", "circle": "path_circle"}
#: Figure of the paper for each experiment.
PAPER_FIGURES = {"straight": "Fig. 13", "spline": "Fig. 14", "circle": "Fig. 15"}
CONVERGENCE_THRESHOLD_M = 0.5
LABELS = {"nhsf": "NHSF", "afpid": "AFPID", "linear": "linear stand-in"}

#: What the paper's text (§5.2.1-5.2.3) says about each comparison; Table 4 values are not
#: in our copy. Each claim: (description, predicate on our metrics {kind: metrics}).
PAPER_CLAIMS = {
    "straight": [
        (
            "MSE of y_b/r lower for AFPID than NHSF (§5.2.1)",
            lambda m: m["afpid"]["mse_y_m2"] < m["nhsf"]["mse_y_m2"],
        ),
        (
            "errors approach zero faster with NHSF (§5.2.1, Fig. 13c-d)",
            lambda m: _faster(m["nhsf"], m["afpid"]),
        ),
    ],
    "spline": [
        (
            "MSE lower for NHSF than AFPID (§5.2.2)",
            lambda m: m["nhsf"]["mse_xy_m2"] < m["afpid"]["mse_xy_m2"],
        ),
        (
            "errors approach zero faster with NHSF (§5.2.2, Fig. 14c-d)",
            lambda m: _faster(m["nhsf"], m["afpid"]),
        ),
    ],
    "circle": [
        (
            "MSE lower for NHSF than AFPID (§5.2.3, Table 4)",
            lambda m: m["nhsf"]["mse_xyz_m2"] < m["afpid"]["mse_xyz_m2"],
        ),
    ],
}


def _faster(a: dict, b: dict) -> bool:
    ta, tb = a["convergence_time_s"], b["convergence_time_s"]
    if ta is None:
        return False
    return tb is None or ta < tb


def convergence_time_s(t_s, error_m, threshold_m: float = CONVERGENCE_THRESHOLD_M):
    """First time after which ``|error| < threshold`` holds to the end, else ``None`` [s]."""
    t_s, error_m = np.asarray(t_s), np.abs(np.asarray(error_m))
    bad = np.nonzero(~(error_m < threshold_m))[0]
    if bad.size == 0:
        return float(t_s[0])
    if bad[-1] == len(error_m) - 1:
        return None
    return float(t_s[bad[-1] + 1])


def path_metrics(record: RunRecord, threshold_m: float = CONVERGENCE_THRESHOLD_M) -> dict:
    """MSEs of x_b/r, y_b/r, z - z_D [m²], convergence time [s], final error [m], fin peaks."""
    x, y, z = (np.asarray(record[c]) for c in ("x_error_m", "y_error_m", "z_error_m"))
    norm = np.sqrt(x * x + y * y + z * z)
    t = np.asarray(record["t_s"])
    tail = t >= t[-1] - 50.0
    mse = [float(np.mean(a * a)) for a in (x, y, z)]
    return {
        "mse_x_m2": mse[0],
        "mse_y_m2": mse[1],
        "mse_z_m2": mse[2],
        "mse_xy_m2": mse[0] + mse[1],
        "mse_xyz_m2": sum(mse),
        "convergence_time_s": convergence_time_s(t, norm, threshold_m),
        "max_error_last_50s_m": float(norm[tail].max()),
        "duration_s": float(t[-1]),
        "max_rudder_deg": math.degrees(float(np.abs(record["rudder_rad"]).max())),
        "max_stern_deg": math.degrees(float(np.abs(record["stern_rad"]).max())),
        "outcome": record.metadata.get("outcome", ""),
    }


def with_kind(scenario: PathScenario, kind: str) -> PathScenario:
    """The scenario with ``[controller] kind`` replaced."""
    return dataclasses.replace(
        scenario, controller=dataclasses.replace(scenario.controller, kind=kind)
    )


def run_all(
    factory: Callable = path_controllers,
    *,
    kinds=("nhsf", "afpid"),
    paths=tuple(PAPER_PATHS),
    progress: Callable[[str], None] | None = None,
    out_dir: str | FilePath | None = None,
    duration_s: float | None = None,
) -> dict[tuple[str, str], RunRecord]:
    """Run every ``(path, kind)`` experiment.

    Parameters
    ----------
    factory : callable
        ``factory(scenario, params) -> (steering, depth or None)``; the scenario's
        ``[controller] kind`` is set to each of ``kinds`` first. Default
        :func:`auvsim.runs.controllers.path_controllers`.
    kinds, paths : sequences of str
        Controller kinds; experiments (keys of :data:`PAPER_PATHS`).
    progress : callable, optional
        Called with a one-line message before and after each run.
    out_dir : path, optional
        Save each record there as ``<path>_<kind>.npz``.
    duration_s : float, optional
        Override the scenarios' durations (short test runs).

    Returns
    -------
    dict
        ``{(path, kind): RunRecord}``.
    """
    results = {}
    for name in paths:
        base = load_path_scenario(PAPER_PATHS[name])
        if duration_s is not None:
            base = dataclasses.replace(
                base, run=dataclasses.replace(base.run, duration_s=float(duration_s))
            )
        for kind in kinds:
            scenario = with_kind(base, kind)
            sim = Simulator(
                timestep_s=scenario.run.timestep_s, control_period_s=scenario.run.control_period_s
            )
            if progress:
                progress(f"path {name} / {kind}: {scenario.run.duration_s:g} s simulated ...")
            record_path = None if out_dir is None else FilePath(out_dir) / f"{name}_{kind}.npz"
            record = run_path_scenario(
                scenario, controllers=factory(scenario, sim.params), sim=sim,
                record_path=record_path,
            )  # fmt: skip
            record.metadata["controller"] = kind
            results[(name, kind)] = record
            if progress:
                m = path_metrics(record)
                progress(
                    f"path {name} / {kind}: {m['outcome']}, converged at "
                    f"{_fmt_time(m['convergence_time_s'])}, MSE x/y/z "
                    f"{m['mse_x_m2']:.3g}/{m['mse_y_m2']:.3g}/{m['mse_z_m2']:.3g} m²"
                )
    return results


def _fmt_time(t) -> str:
    return "never" if t is None else f"{t:.1f} s"


def table4_rows(results: dict, labels: dict | None = None) -> list[Row]:
    """Table 4 (MSE of the path errors per controller per path), convergence times, and the
    paper's qualitative claims checked against our numbers, as report rows."""
    labels = {**LABELS, **(labels or {})}
    metrics = {key: path_metrics(rec) for key, rec in results.items()}
    rows = []
    for name in PAPER_PATHS:
        kinds = [k for (p, k) in metrics if p == name]
        for kind in kinds:
            m = metrics[(name, kind)]
            who = f"{name}, {labels.get(kind, kind)}"
            for axis, key in (("x_b/r", "mse_x_m2"), ("y_b/r", "mse_y_m2"), ("z", "mse_z_m2")):
                rows.append(
                    Row(
                        "Path following: Table 4 (MSE)",
                        f"MSE {axis} [m²], {who}",
                        "— (Table 4 values not in our copy)",
                        f"{m[key]:.4g}",
                        f"whole run of {m['duration_s']:.0f} s, transient included",
                    )
                )
            rows.append(
                Row(
                    "Path following: convergence",
                    f"time to |error| < {CONVERGENCE_THRESHOLD_M} m for good [s], {who}",
                    "—",
                    _fmt_time(m["convergence_time_s"]),
                    f"max |error| over the last 50 s: {m['max_error_last_50s_m']:.3g} m; "
                    f"max rudder {m['max_rudder_deg']:.1f}°, stern {m['max_stern_deg']:.1f}°; "
                    f"{m['outcome']}",
                )
            )
        by_kind = {k: metrics[(name, k)] for k in kinds}
        for claim, check in PAPER_CLAIMS[name]:
            if not {"nhsf", "afpid"} <= set(by_kind):
                continue
            ok = check(by_kind)
            rows.append(
                Row(
                    "Path following: paper's comparison",
                    f"{name}: {claim}",
                    "claimed",
                    "holds" if ok else "does not hold",
                    ("agrees" if ok else "disagrees") + f" ({labels['nhsf']} vs {labels['afpid']})",
                )
            )
    return rows


# ------------------------------------------------------------------------------ figures
def plot_all(results: dict, out_dir: str | FilePath, labels=None) -> list[FilePath]:
    """Figures 13-15 (one PNG ``path_<name>.png`` per experiment present in ``results``)."""
    from auvsim.experiments import figures

    labels = {**LABELS, **(labels or {})}
    names = dict.fromkeys(p for p, _ in results)
    return [
        figures.path_following(
            {labels.get(k, k): r for (p, k), r in results.items() if p == name},
            FilePath(out_dir) / f"path_{name}.png",
            title=f"{name} path ({PAPER_FIGURES.get(name, '')}a)",
            three_d=name == "circle",
        )
        for name in names
    ]
