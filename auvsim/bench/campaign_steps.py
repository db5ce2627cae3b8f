"""``auvsim bench --campaign-steps SPEC``: a campaign's per-run metrics at several physics
steps, the evidence for a spec's ``timestep_s``.

The convergence study (:mod:`auvsim.bench.convergence`) checks a step on one 600 s
steering run; a campaign varies the plant, the current and the start, so the step is
checked again on the campaign's own rows: the first chunk of ``SPEC`` (or its first
``runs`` rows) runs at each step of ``steps_s`` with everything else equal (same rows, law,
noise seeds), and every metric of :data:`auvsim.runs.metrics.METRICS` is compared with the
first step's (the reference, the smallest): largest absolute and relative difference over
the runs, and how many runs' settling time or ``diverged`` flag differ. Settling is read
at the control instants, so it moves only for a run whose error crosses the band's edge
within the step's error of a control instant. Accuracy only; timings are printed for
information (one run each, never asserted).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from auvsim.experiments.campaign import rows_results
from auvsim.physics.vehicle import load_vehicle
from auvsim.runs.metrics import METRICS
from auvsim.scenarios.campaign_spec import load_campaign_spec, sample
from auvsim.scenarios.scenario import with_duration, with_timestep

#: Steps compared by default [s]: the scenario default, then 20 and 50 ms.
STEPS_S = (0.01, 0.02, 0.05)


def chunk_at_steps(spec_path: str | Path, steps_s=STEPS_S, *, runs: int | None = None,
                   duration_s: float | None = None) -> dict[float, list[dict]]:  # fmt: skip
    """The first chunk's results (or its first ``runs`` rows) at each physics step [s].

    ``duration_s`` replaces the spec's run length [s] (e.g. a short check). The spec's own
    ``timestep_s`` is replaced by each step; each step is validated as that key is.
    """
    path = Path(spec_path)
    spec, scenario = load_campaign_spec(path)
    rows = sample(spec)[: spec.chunk_size if runs is None else runs]
    scenario = with_duration(scenario, duration_s, "duration_s")
    vehicle = load_vehicle()
    out = {}
    for step in steps_s:
        this = with_timestep(scenario, step, f"step {step}")
        started = time.perf_counter()
        out[step] = rows_results(rows, this, vehicle, str(path))
        print(f"  {len(rows)} runs x {this.run.duration_s:g} s at {step * 1e3:g} ms: "
              f"{time.perf_counter() - started:.1f} s wall", flush=True)  # fmt: skip
    return out


def compare(reference: list[dict], other: list[dict]) -> dict[str, dict[str, float]]:
    """Per metric: ``max_abs``, ``max_rel`` (against the reference's |value|, over runs
    where it is non-zero) and ``changed`` (runs whose value differs at all; equal
    infinities and NaN = NaN count as equal)."""
    out = {}
    for name in METRICS:
        a = np.array([r[name] for r in reference], dtype=float)
        b = np.array([r[name] for r in other], dtype=float)
        same = (a == b) | (np.isnan(a) & np.isnan(b))
        finite = np.isfinite(a) & np.isfinite(b)
        diff = np.abs(a[finite] - b[finite])
        base = np.abs(a)[finite]
        rel = diff[base > 0] / base[base > 0]
        out[name] = {
            "max_abs": float(diff.max()) if diff.size else 0.0,
            "max_rel": float(rel.max()) if rel.size else 0.0,
            "changed": int((~same).sum()),
            "changed_to_or_from_inf": int((~same & (np.isinf(a) | np.isinf(b))).sum()),
        }
    return out


def print_report(spec_path: str | Path, steps_s=STEPS_S) -> None:
    """Run :func:`chunk_at_steps` and print each step's differences from the first."""
    names = ", ".join(f"{s * 1e3:g} ms" for s in steps_s)
    print(f"{spec_path}: first chunk at physics steps {names}")
    results = chunk_at_steps(spec_path, steps_s)
    steps = list(results)
    reference = results[steps[0]]
    for step in steps[1:]:
        other = results[step]
        print(f"\n{step * 1e3:g} ms against {steps[0] * 1e3:g} ms ({len(reference)} runs):")
        print(f"  {'metric':18s} {'max |diff|':>11s} {'max rel':>9s} {'runs changed':>13s}")
        for name, d in compare(reference, other).items():
            inf = d["changed_to_or_from_inf"]
            extra = f" ({inf} to or from inf)" if inf else ""
            diffs = f"{d['max_abs']:11.3g} {d['max_rel']:9.3g} {d['changed']:13d}"
            print(f"  {name:18s} {diffs}{extra}")
        moved = [(a["run"], a["settling_time_s"], b["settling_time_s"])
                 for a, b in zip(reference, other, strict=True)
                 if a["settling_time_s"] != b["settling_time_s"]]  # fmt: skip
        for run, a, b in moved:
            print(f"  run {run}: settling {a:g} s -> {b:g} s")
