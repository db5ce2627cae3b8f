"""``auvsim bench --convergence``: how the physics step's integrator and size change the
600 s steering run, and speed at equal accuracy beside PythonVehicleSimulator.

For each MuJoCo integrator (:data:`INTEGRATORS`) and physics step (:data:`STEPS_S`) the
shipped ``steering`` scenario (NHSF law, noise seed 0, control every 0.1 s, commands and
noise held over each control period, so every step size sees the same inputs) runs
600 s; its record is compared with the reference run, RK4 at 1 ms
(:data:`REFERENCE`), row by row at the 0.1 s control instants:

* trajectory error: 3-D position distance [m] and wrapped yaw difference [deg], max and RMS;
* the paper's printed numbers: the rows ``auvsim reproduce`` prints for this run
  (:func:`auvsim.experiments.reproduce.steering_rows`: R_a of eq. 32, yaw MSE, max rudder,
  overshoot and settling of each step), as printed, kept or not against the reference's;
* speed: simulated seconds per wall second of the whole run (:func:`run_scenario`).

The peer (:mod:`auvsim.bench.peer`): its Euler at 0.02 s against RK4 of its own equations
at 0.02 s (autopilot held over each 0.02 s, as in its loop), over :data:`PEER_HORIZON_S`
(each of its derivatives costs about as much as 30 auvsim physics steps, so a 600 s
reference would take minutes). That RK4 differs from RK4 at 0.01 s by 3.6e-8 m over the
100 s, 1.6e6 times less than the Euler error it measures (measured 2026-12-17; the
same check on 4 s is ``tests/bench/test_convergence.py``); auvsim's error over the same first
:data:`PEER_HORIZON_S` of its records gives "equal or better accuracy". Speeds are timed in
the same process in turn, best of k. Printed, never asserted.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from auvsim.errors import SimulationDiverged
from auvsim.physics.simulator import Simulator
from auvsim.physics.vehicle import load_vehicle
from auvsim.runs.compose import run_scenario
from auvsim.runs.controller_factory import scenario_controllers
from auvsim.scenarios.scenario import load_scenario
from controllers.angles import wrap_angle
from telemetry.record import RunRecord

INTEGRATORS = ("RK4", "EULER", "IMPLICITFAST", "IMPLICIT")
STEPS_S = (0.0025, 0.005, 0.01, 0.02, 0.05)
REFERENCE = ("RK4", 0.001)
#: Horizon of the peer's error and of auvsim's error compared with it [s].
PEER_HORIZON_S = 100.0


@dataclass
class Case:
    """One run of the study: ``integrator`` at ``timestep_s`` [s]."""

    integrator: str
    timestep_s: float
    record: RunRecord
    wall_s: float
    diverged: str | None = None

    @property
    def sim_per_wall(self) -> float:
        """Simulated seconds per wall second."""
        return float(self.record["t_s"][-1]) / self.wall_s


def run_case(scenario, vehicle, controller, integrator: str, timestep_s: float) -> Case:
    """The scenario on a simulator with ``integrator`` (a ``mjtIntegrator`` name without
    ``mjINT_``) at ``timestep_s``; a divergence is a result (its record up to then)."""
    sim = Simulator(vehicle, timestep_s=timestep_s, control_period_s=scenario.run.control_period_s)
    sim.model.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator}")
    start = time.perf_counter()
    diverged = None
    try:
        record = run_scenario(scenario, sim=sim, controllers=(controller, None))
    except SimulationDiverged as exc:
        record, diverged = exc.record, f"diverged at {exc.time_s:.1f} s"
    return Case(integrator, timestep_s, record, time.perf_counter() - start, diverged)


def trajectory_error(record: RunRecord, reference: RunRecord, until_s=None) -> dict[str, float]:
    """Position (3-D distance [m]) and yaw (wrapped [deg]) error of ``record`` against
    ``reference``, max and RMS over their common control instants (up to ``until_s`` [s]).

    Rows are matched by index (both at the same control period from t = 0).
    """
    n = min(len(record["t_s"]), len(reference["t_s"]))
    t = reference["t_s"][:n]
    if not np.allclose(record["t_s"][:n], t, rtol=0, atol=1e-6):
        raise ValueError("records on different time bases (control periods differ)")
    if until_s is not None:
        n = int(np.searchsorted(t, until_s + 1e-9))

    def column(rec, name):
        return np.asarray(rec[name][:n], dtype=float)

    position = np.sqrt(sum((column(record, c) - column(reference, c)) ** 2
                           for c in ("north_m", "east_m", "down_m")))  # fmt: skip
    yaw = np.degrees(np.abs(wrap_angle(column(record, "yaw_rad") - column(reference, "yaw_rad"))))
    return {
        "position_max_m": float(position.max()),
        "position_rms_m": float(np.sqrt(np.mean(position**2))),
        "yaw_max_deg": float(yaw.max()),
        "yaw_rms_deg": float(np.sqrt(np.mean(yaw**2))),
    }


def printed_numbers(record: RunRecord, scenario) -> dict[str, str]:
    """``{quantity: value as printed}`` of the report's rows of this steering run."""
    from auvsim.experiments.reproduce import steering_rows

    rows = steering_rows("", record, scenario, scenario.controller.wsu)
    return {row.quantity: row.ours for row in rows}


def changed_numbers(case: dict[str, str], reference: dict[str, str]) -> list[str]:
    """Quantities whose printed value differs from the reference's (missing ones too)."""
    return [q for q, value in reference.items() if case.get(q) != value]


def study(integrators=INTEGRATORS, steps_s=STEPS_S, reference=REFERENCE, duration_s=600.0):
    """The reference and every case of the table (each run once; its wall time kept).

    Returns
    -------
    (Case, list[Case], scenario, controller, vehicle)
    """
    vehicle = load_vehicle()
    scenario = load_scenario("steering")
    scenario = replace(scenario, run=replace(scenario.run, duration_s=duration_s))
    controller, _ = scenario_controllers(scenario, vehicle.params)
    ref = run_case(scenario, vehicle, controller, *reference)
    cases = [run_case(scenario, vehicle, controller, integrator, h)
             for integrator in integrators for h in steps_s]  # fmt: skip
    return ref, cases, scenario, controller, vehicle


def print_report(repeats: int = 3, duration_s: float = 600.0) -> None:
    """Print the convergence table, the largest step that keeps the printed numbers, and
    the side-by-side with PythonVehicleSimulator (skipped with the reason when absent)."""
    from auvsim.bench import peer
    from auvsim.bench.physics import best_in_turn

    ref, cases, scenario, controller, vehicle = study(duration_s=duration_s)
    ref_numbers = printed_numbers(ref.record, scenario)
    print(
        f"convergence: steering scenario, {duration_s:g} s, NHSF, control 0.1 s; reference "
        f"{ref.integrator} at {ref.timestep_s * 1e3:g} ms ({ref.sim_per_wall:.0f} sim s/s); "
        f"{len(ref_numbers)} printed numbers of auvsim reproduce"
    )
    print(
        f"{'integrator':>12} {'step ms':>7} {'pos max m':>10} {'pos rms m':>10} "
        f"{'yaw max deg':>11} {'yaw rms deg':>11} {'digits kept':>11} {'sim s/s':>8}"
    )
    kept_steps: dict[str, float] = {}
    for case in cases:
        e = trajectory_error(case.record, ref.record)
        changed = changed_numbers(printed_numbers(case.record, scenario), ref_numbers)
        kept = f"{len(ref_numbers) - len(changed)}/{len(ref_numbers)}"
        if not changed and case.diverged is None:
            kept_steps[case.integrator] = max(kept_steps.get(case.integrator, 0), case.timestep_s)
        print(
            f"{case.integrator:>12} {case.timestep_s * 1e3:7.4g} {e['position_max_m']:10.3g} "
            f"{e['position_rms_m']:10.3g} {e['yaw_max_deg']:11.3g} {e['yaw_rms_deg']:11.3g} "
            f"{kept:>11} {case.sim_per_wall:8.0f}" + (f"  {case.diverged}" if case.diverged else "")
        )
        if changed and case.diverged is None:
            shown = "; ".join(f"{q}: {printed_numbers(case.record, scenario).get(q)} vs "
                              f"{ref_numbers[q]}" for q in changed[:3])  # fmt: skip
            print(f"{'':>21}changed: {shown}" + (" ..." if len(changed) > 3 else ""))
    for integrator in dict.fromkeys(c.integrator for c in cases):
        step = kept_steps.get(integrator)
        print(
            f"largest step keeping every printed number, {integrator}: "
            + (f"{step * 1e3:g} ms" if step else "none of the steps")
        )
    _print_peer(peer, best_in_turn, cases, ref, scenario, controller, vehicle, repeats)


def _print_peer(peer, best_in_turn, cases, ref, scenario, controller, vehicle, repeats):
    folder, reason = peer.find_folder()
    if folder is None:
        print(f"side by side with PythonVehicleSimulator: skipped ({reason})")
        return
    pvs = peer.load(folder)
    horizon = PEER_HORIZON_S
    euler, _ = peer.shipped_run(pvs, horizon)
    pvs_error = peer.eta_error(euler, peer.rk4_run(pvs, horizon, substeps=1))
    print(
        f"PythonVehicleSimulator remus100 (depthHeadingAutopilot, its simulate), first "
        f"{horizon:g} s: Euler 0.02 s against RK4 of its equations at 0.02 s: position max "
        f"{pvs_error['position_max_m']:.3g} m (rms {pvs_error['position_rms_m']:.3g}), yaw max "
        f"{pvs_error['yaw_max_deg']:.3g} deg (rms {pvs_error['yaw_rms_deg']:.3g})"
    )
    equal = [c for c in cases if c.diverged is None
             and _no_worse(trajectory_error(c.record, ref.record, horizon), pvs_error)]  # fmt: skip
    if not equal:
        print("no auvsim case is as accurate as the peer over that horizon")
        return
    best = max(equal, key=lambda c: c.sim_per_wall)
    e = trajectory_error(best.record, ref.record, horizon)
    print(
        f"auvsim at equal or better accuracy (fastest case, first {horizon:g} s): "
        f"{best.integrator} {best.timestep_s * 1e3:g} ms, position max "
        f"{e['position_max_m']:.3g} m, yaw max {e['yaw_max_deg']:.3g} deg"
    )
    default = next((c for c in cases if (c.integrator, c.timestep_s) == ("RK4", 0.01)), None)
    contenders = {"peer": lambda: peer.shipped_run(pvs, horizon)}
    chosen = {"auvsim": best} | ({"auvsim default": default} if default else {})
    for name, case in chosen.items():
        contenders[name] = (lambda c=case: run_case(scenario, vehicle, controller,
                                                    c.integrator, c.timestep_s))  # fmt: skip
    wall = best_in_turn(contenders, repeats)
    peer_rate = horizon / wall["peer"]
    print(f"timed in turn, best of {repeats} (simulated s per wall s):")
    print(f"  peer, its simulate, Euler 0.02 s, {horizon:g} s   {peer_rate:9.1f}")
    for name, case in chosen.items():
        rate = float(case.record["t_s"][-1]) / wall[name]
        print(
            f"  {name}: {case.integrator} {case.timestep_s * 1e3:g} ms, "
            f"{case.record['t_s'][-1]:g} s run  {rate:9.1f}"
            f"   ratio {rate / peer_rate:6.1f}x  (goal >= 10)"
        )


def _no_worse(ours: dict[str, float], theirs: dict[str, float]) -> bool:
    return ours["position_max_m"] <= theirs["position_max_m"] and (
        ours["yaw_max_deg"] <= theirs["yaw_max_deg"]
    )
