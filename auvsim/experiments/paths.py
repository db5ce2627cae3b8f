"""The paper's path-following experiments (§5.2): runs, Figs 13-15, Table 4.

Three shipped scenarios at u = 2 m/s, Xi = 10 m (``auvsim/scenarios/path_*.toml``):
straight path from (-30, 30), spline from (20, -10) (our coefficients, the paper's
Table 3 is missing; see ``path_spline.toml``), circle of radius 100 m at 30 m depth from
(0, 0, 30). Each is run with every controller kind asked for (default NHSF and AFPID).

Metrics per run: the mean square of the path-frame errors x_b/r, y_b/r, z - z_D, and the
convergence time: the first time after which the error norm sqrt(x² + y² + z²) stays below
0.5 m to the end of the run (``None`` if it never does). The two controllers of a path are
compared over the same duration (up to the earlier end of their runs), twice: the whole
run (Table 4's sense; the paper does not say which window, the transient is included) and
after convergence (from the later of the two convergence times). A verdict is "holds",
"does not hold" or "within noise" (values less than :data:`NOISE_MARGIN` apart).

The copy of the paper we work from (a text extraction) has the text of §5.2 but not the numbers of
Table 4 (nor Table 3), so the "paper" column holds the text's qualitative claims.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path as FilePath

import numpy as np

from auvsim.experiments.report import AT_LEAST, Claim, Row, fmt_number, judge
from auvsim.physics.simulator import Simulator
from auvsim.runs.compose import run_scenario
from auvsim.runs.controller_factory import scenario_controllers
from auvsim.scenarios.scenario import Scenario, load_scenario
from telemetry.record import RunRecord

#: Shipped scenario of each §5.2 experiment.
PAPER_PATHS = {"straight": "path_straight", "spline": "path_spline", "circle": "path_circle"}
#: Figure of the paper for each experiment.
PAPER_FIGURES = {"straight": "Fig. 13", "spline": "Fig. 14", "circle": "Fig. 15"}
CONVERGENCE_THRESHOLD_M = 0.5
LABELS = {"nhsf": "NHSF", "afpid": "AFPID", "linear": "linear stand-in"}

#: Relative difference under which a comparison's verdict is "within noise": the two
#: values differ by less than this fraction of the larger.
NOISE_MARGIN = 0.02

#: What the paper's text (§5.2.1-5.2.3) says about each comparison; Table 4 values are not
#: in our copy. Each claim: (description, metric of :func:`path_metrics`, the kind the
#: paper says is lower, the other kind, whether it is compared after convergence too).
#: The whole-run comparison (Table 4's sense) is the claim's verdict in the report's table.
PAPER_CLAIMS = {
    "straight": [
        ("MSE of y_b/r lower for AFPID than NHSF (§5.2.1)", "mse_y_m2", "afpid", "nhsf", True),
        ("errors approach zero faster with NHSF (§5.2.1, Fig. 13c-d)", "convergence_time_s",
         "nhsf", "afpid", False),
    ],
    "spline": [
        ("MSE lower for NHSF than AFPID (§5.2.2)", "mse_xy_m2", "nhsf", "afpid", True),
        ("errors approach zero faster with NHSF (§5.2.2, Fig. 14c-d)", "convergence_time_s",
         "nhsf", "afpid", False),
    ],
    "circle": [
        ("MSE lower for NHSF than AFPID (§5.2.3, Table 4)", "mse_xyz_m2", "nhsf", "afpid", True),
    ],
}  # fmt: skip


def verdict(claimed_lower: float | None, other: float | None, margin: float = NOISE_MARGIN):
    """``("holds" | "does not hold" | "within noise", relative difference)`` of the claim
    ``claimed_lower < other``; ``None`` (never converged) counts as +inf, and two of them
    are "not comparable".

    The relative difference is ``(other - claimed_lower) / max(|claimed_lower|, |other|)``
    (> 0 when the claim holds); up to ``margin`` in magnitude the verdict is "within noise"
    (:func:`auvsim.experiments.report.judge` of ``rel >= 0``).
    """
    a = math.inf if claimed_lower is None else float(claimed_lower)
    b = math.inf if other is None else float(other)
    if math.isinf(a) and math.isinf(b):
        return "not comparable", 0.0
    if a == b:
        return "within noise", 0.0
    if math.isinf(a) or math.isinf(b):
        return ("holds" if a < b else "does not hold"), math.copysign(1.0, b - a)
    rel = (b - a) / max(abs(a), abs(b))
    return judge(rel, AT_LEAST, 0.0, margin), rel


def convergence_time_s(t_s, error_m, threshold_m: float = CONVERGENCE_THRESHOLD_M):
    """First time after which ``|error| < threshold`` holds to the end, else ``None`` [s]."""
    t_s, error_m = np.asarray(t_s), np.abs(np.asarray(error_m))
    bad = np.nonzero(~(error_m < threshold_m))[0]
    if bad.size == 0:
        return float(t_s[0])
    if bad[-1] == len(error_m) - 1:
        return None
    return float(t_s[bad[-1] + 1])


def path_metrics(
    record: RunRecord,
    threshold_m: float = CONVERGENCE_THRESHOLD_M,
    *,
    t_start_s: float = 0.0,
    t_end_s: float | None = None,
) -> dict:
    """MSEs of x_b/r, y_b/r, z - z_D [m²], convergence time [s], final error [m], fin peaks.

    Over the window ``t_start_s <= t <= t_end_s`` (default the whole record); the
    convergence time is that of the samples up to ``t_end_s``.
    """
    t_all = np.asarray(record["t_s"])
    end = t_all[-1] if t_end_s is None else float(t_end_s)
    upto = t_all <= end + 1e-9
    keep = upto & (t_all >= t_start_s - 1e-9)
    x, y, z = (np.asarray(record[c]) for c in ("x_error_m", "y_error_m", "z_error_m"))
    norm = np.sqrt(x * x + y * y + z * z)
    t = t_all[keep]
    tail = keep & (t_all >= t[-1] - 50.0)
    mse = [float(np.mean(a[keep] ** 2)) for a in (x, y, z)]
    return {
        "mse_x_m2": mse[0],
        "mse_y_m2": mse[1],
        "mse_z_m2": mse[2],
        "mse_xy_m2": mse[0] + mse[1],
        "mse_xyz_m2": sum(mse),
        "convergence_time_s": convergence_time_s(t_all[upto], norm[upto], threshold_m),
        "max_error_last_50s_m": float(norm[tail].max()),
        "duration_s": float(t[-1] - t[0]),
        "window_s": (float(t[0]), float(t[-1])),
        "max_rudder_deg": math.degrees(float(np.abs(record["rudder_rad"][keep]).max())),
        "max_stern_deg": math.degrees(float(np.abs(record["stern_rad"][keep]).max())),
        "outcome": record.metadata.get("outcome", ""),
    }


def with_kind(scenario: Scenario, kind: str) -> Scenario:
    """The scenario with ``[controller] kind`` replaced."""
    return dataclasses.replace(
        scenario, controller=dataclasses.replace(scenario.controller, kind=kind)
    )


def run_all(
    factory: Callable = scenario_controllers,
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
        :func:`auvsim.runs.controller_factory.scenario_controllers`.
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
        base = load_scenario(PAPER_PATHS[name])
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
            record = run_scenario(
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


def comparison_windows(records: dict) -> tuple[float, float | None]:
    """(common end [s], start of the after-convergence window [s] or None) for one path.

    Both controllers are compared over the same duration, up to the earlier end of their
    runs; the after-convergence window starts at the later of their convergence times
    (both have converged there) and is ``None`` if either never converges.
    """
    end = min(float(r["t_s"][-1]) for r in records.values())
    times = [path_metrics(r, t_end_s=end)["convergence_time_s"] for r in records.values()]
    return end, (None if any(t is None for t in times) else max(times))


#: The "paper" cell of a Table 4 row: what the paper's text says of that path's MSE (our
#: copy has the text of §5.2, not the table's numbers).
TABLE4_TEXT = {
    "straight": "AFPID's y MSE lower (§5.2.1 text; numbers not in our copy)",
    "spline": "NHSF's MSE lower (§5.2.2 text; numbers not in our copy)",
    "circle": "NHSF's MSE lower (§5.2.3 text; numbers not in our copy)",
}
#: The axes each of those sentences is about (the straight path's is y only).
TABLE4_AXES = {
    "straight": ("y_b/r",),
    "spline": ("x_b/r", "y_b/r"),
    "circle": ("x_b/r", "y_b/r", "z"),
}


def _sentence(claim: str) -> str:
    """``"MSE ... (§5.2.1)"`` -> ``("MSE ...", "§5.2.1")``-style split for the verdict table."""
    text, _, where = claim.partition(" (")
    return text, where.rstrip(")")


def table4_rows(results: dict, labels: dict | None = None) -> list[Row]:
    """Table 4 (MSE of the path errors per controller per path) over the same duration for
    both controllers, whole run and after convergence; convergence times; the paper's
    qualitative claims with a verdict per window (:func:`verdict`), as report rows."""
    labels = {**LABELS, **(labels or {})}
    rows = []
    for name in PAPER_PATHS:
        recs = {k: rec for (p, k), rec in results.items() if p == name}
        if not recs:
            continue
        end, start = comparison_windows(recs)
        whole = {k: path_metrics(r, t_end_s=end) for k, r in recs.items()}
        after = (
            {k: path_metrics(r, t_start_s=start, t_end_s=end) for k, r in recs.items()}
            if start is not None
            else None
        )
        for kind, m in whole.items():
            who = f"{name}, {labels.get(kind, kind)}"
            for axis, key in (("x_b/r", "mse_x_m2"), ("y_b/r", "mse_y_m2"), ("z", "mse_z_m2")):
                rows.append(
                    Row("Path following: Table 4 (MSE)", f"MSE {axis} [m²], {who}",
                        TABLE4_TEXT[name] if axis in TABLE4_AXES[name] else "—",
                        fmt_number(m[key]),
                        f"whole run 0–{end:.1f} s (both controllers), transient included")
                )  # fmt: skip
                if after is not None:
                    rows.append(
                        Row("Path following: MSE after convergence",
                            f"MSE {axis} [m²], {who}", "—", fmt_number(after[kind][key]),
                            f"window {start:.1f}–{end:.1f} s: both controllers within "
                            f"{CONVERGENCE_THRESHOLD_M:g} m for good")
                    )  # fmt: skip
            rows.append(
                Row("Path following: convergence",
                    f"time to |error| < {CONVERGENCE_THRESHOLD_M:g} m for good [s], {who}", "—",
                    _fmt_time(m["convergence_time_s"]),
                    f"max |error| over the last 50 s: {m['max_error_last_50s_m']:.3g} m; "
                    f"max rudder {m['max_rudder_deg']:.1f}°, stern {m['max_stern_deg']:.1f}°; "
                    f"run of {recs[kind]['t_s'][-1]:.1f} s, compared up to {end:.1f} s; "
                    f"{m['outcome']}")
            )  # fmt: skip
        for claim, key, lower, other, windowed in PAPER_CLAIMS[name]:
            if not {lower, other} <= set(recs):
                continue
            sense = (
                ""
                if key == "convergence_time_s"
                else ", the paper's Table 4 sense: its sentence is about this window"
            )
            windows = [("whole run", whole, f"0–{end:.1f} s{sense}")]  # fmt: skip
            if windowed:
                windows.append(("after convergence", after, "" if start is None else
                                f"{start:.1f}–{end:.1f} s, both within "
                                f"{CONVERGENCE_THRESHOLD_M:g} m"))  # fmt: skip
            for label, metrics, window in windows:
                if metrics is None:
                    rows.append(
                        Row("Path following: paper's comparison", f"{name}: {claim}, {label}",
                            "claimed", "not comparable", "a controller never converges")
                    )  # fmt: skip
                    continue
                a, b = metrics[lower][key], metrics[other][key]
                result, rel = verdict(a, b)
                unit = "s" if key == "convergence_time_s" else "m²"
                if label == "whole run" and a is not None and b is not None:
                    text, where = _sentence(claim)
                    later = ""
                    if windowed and after is not None:
                        la, lb = after[lower][key], after[other][key]
                        r2, rel2 = verdict(la, lb)
                        later = (f"; after both converge ({start:.1f}–{end:.1f} s): {r2}, "
                                 f"{100 * rel2:+.2f} %")  # fmt: skip
                    rows.append(
                        Claim(f"{name.capitalize()} path: {text}.", where,
                              f"({labels.get(other, other)} − {labels.get(lower, lower)}) / "
                              "larger, whole run", rel, AT_LEAST, 0.0, NOISE_MARGIN,
                              f"{labels.get(lower, lower)} {_fmt_value(a)} vs "
                              f"{labels.get(other, other)} {_fmt_value(b)} {unit} over 0–"
                              f"{end:.1f} s{later}")
                    )  # fmt: skip
                rows.append(
                    Row("Path following: paper's comparison", f"{name}: {claim}, {label}",
                        "claimed", result,
                        f"{labels.get(lower, lower)} {_fmt_value(a)} vs "
                        f"{labels.get(other, other)} {_fmt_value(b)} {unit}: relative "
                        f"difference {100 * rel:+.2f} % of the larger (verdict within noise "
                        f"below ±{100 * NOISE_MARGIN:g} %); window {window}")
                )  # fmt: skip
    return rows


def _fmt_value(x) -> str:
    return "never" if x is None else fmt_number(x)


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
