"""Benchmark: real-time factor of the lockstep runs with the real autopilots, and its split.

PX4 SITL (HIL_SENSOR at 250 Hz, :mod:`auvsim.runs.hil`) and ArduSub SITL (JSON frames at
400 Hz, :mod:`auvsim.runs.sitl`) each fly the INFANTE at ``--speed-factor max`` for a fixed
simulated time, with the shipped scenarios' sensors (PX4: TYPICAL noise, WMM field; both: the
DVL and USBL). Each is timed beside a baseline in the same run: the same loop against
:mod:`auvsim.bench.echo_peer`, a process that answers at once, i.e. auvsim's own ceiling.
Printed: real-time factor (simulated / wall time of the lockstep steps) and the split of a
step's wall time into auvsim's work, the link's socket calls and the wait for the autopilot
(:mod:`telemetry.step_profile`). Nothing is asserted.

The autopilots run disarmed (no ground station arms them): their estimators and control
loops still run every step, the outputs stay at zero. A folder that is not given skips that
autopilot with the reason. PX4 needs TCP port 4560 and ArduSub UDP 9002 (and 5760, 5762) on
this machine: run one SITL at a time (``flock /tmp/auvsim-sitl.lock auvsim bench --lockstep``).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from auvsim.physics import inertial_sensors, navigation_sensors
from auvsim.physics.ocean import OceanConfig, SeafloorConfig
from auvsim.physics.simulator import Simulator
from auvsim.physics.start import VehicleStart
from auvsim.physics.vehicle import load_vehicle
from auvsim.runs.hil import run_hil
from auvsim.runs.sitl import DEFAULT_START, run_sitl
from telemetry.autopilots import ARDUSUB_PARAMS, px4_launch
from telemetry.autopilots.ardupilot_json import JsonSitlEndpoint
from telemetry.autopilots.navigation import ArduSubNavigationLink
from telemetry.autopilots.px4_hil import AutopilotNotHeardError, AutopilotSilentError, HilBridge
from telemetry.mavlink.geodesy import DEFAULT_ORIGIN
from telemetry.mavlink.transport import Transport, parse_url
from telemetry.step_profile import format_summary

PX4_RATE_HZ, ARDUSUB_RATE_HZ = 250.0, 400.0
#: Simulated time of a PX4 run [s]: about 10 s of start-up (real time), then lockstep.
PX4_SIM_S = 60.0
ARDUSUB_SIM_S = 30.0
SEAFLOOR_M = 30.0
ARDUSUB_SPEEDUP = 100.0


#: The world of the runs: a flat seafloor SEAFLOOR_M down, which the DVL locks on.
OCEAN = OceanConfig(seafloor=SeafloorConfig(depth_m=SEAFLOOR_M))


def _navigation(seed: int = 0) -> navigation_sensors.NavigationSuite:
    return navigation_sensors.NavigationSuite(
        seed, dvl=navigation_sensors.DVL_A50, usbl=navigation_sensors.USBL_UGPS_G2
    )


def _log(path: Path):
    return open(path, "wb")  # noqa: SIM115 (closed by _stop)


def _stop(process: subprocess.Popen, log) -> None:
    """End our own child, by its handle."""
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(5.0)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(5.0)
    log.close()


def _echo(kind: str, port: int, seconds: float, log) -> subprocess.Popen:
    argv = [sys.executable, "-m", "auvsim.bench.echo_peer", kind, str(port), f"{seconds:g}"]
    return subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT)  # auvsim importable


# ============================================================================ PX4
def run_px4(peer: str, sim_s: float, scratch: Path, px4_dir: Path | None = None) -> dict:
    """One PX4 lockstep run against ``peer`` ("px4": the SITL in ``px4_dir``, "echo": the
    echo peer); returns the record's metadata (``profile``, ``silent_steps``, ...)."""
    url = "tcpin:127.0.0.1:4560" if peer == "px4" else "tcpin:127.0.0.1:0"
    bridge = HilBridge(
        url,
        timeout_s=10.0,
        connect_timeout_s=60.0,
        startup_timeout_s=60.0,
        origin=DEFAULT_ORIGIN,
        sensors=inertial_sensors.SensorSuite(
            inertial_sensors.TYPICAL,
            inertial_sensors.wmm_field_ned_gauss(*DEFAULT_ORIGIN),
            0,
            **load_vehicle().params.water,
        ),
        navigation=_navigation(),
    )
    log = _log(scratch / f"{peer}-px4.log")
    if peer == "px4":
        argv, work, env = px4_launch(px4_dir, scratch)
        process = subprocess.Popen(
            argv, cwd=work, env=env, stdout=log, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
        )  # fmt: skip
    else:
        process = _echo("px4", bridge.link.local_port, sim_s + 60.0, log)
    period = 1.0 / PX4_RATE_HZ
    sim = Simulator(control_period_s=period, timestep_s=period, ocean=OCEAN)
    try:
        record = run_hil(bridge, sim_s, sim=sim, start=VehicleStart(at_rest=True))
    finally:
        _stop(process, log)
    return record.metadata


# ============================================================================ ArduSub
class _Listener(threading.Thread):
    """Holds a TCP connection to ArduSub's SERIAL0 (SITL waits for one) and discards its
    MAVLink stream (bytes only: nothing is decoded in auvsim's process)."""

    def __init__(self, port: int, timeout_s: float):
        super().__init__(daemon=True)
        self.url, self.timeout_s = parse_url(f"tcp:127.0.0.1:{port}"), timeout_s
        self.done = threading.Event()

    def run(self):
        deadline = time.monotonic() + self.timeout_s
        while not self.done.is_set() and time.monotonic() < deadline:
            try:
                transport = Transport(self.url)
            except OSError:
                time.sleep(0.2)
                continue
            while not self.done.is_set() and transport.connections:
                transport.wait(0.5)
                transport.receive()
            transport.close()
            return


def run_ardusub(peer: str, sim_s: float, scratch: Path, ardusub_dir: Path | None = None) -> dict:
    """One ArduSub lockstep run against ``peer`` ("ardusub": the SITL in ``ardusub_dir``,
    "echo": the echo peer); returns the record's metadata."""
    dt = 1.0 / ARDUSUB_RATE_HZ
    sim = Simulator(timestep_s=dt, control_period_s=dt, ocean=OCEAN)
    log = _log(scratch / f"{peer}-ardusub.log")
    listener = None
    if peer == "ardusub":
        endpoint = JsonSitlEndpoint("127.0.0.1", 9002, timeout_s=5.0)
        shutil.copy(Path(ardusub_dir) / "sub.parm", scratch / "sub.parm")
        shutil.copy(ARDUSUB_PARAMS, scratch / "infante.parm")
        argv = [str(Path(ardusub_dir) / "ardusub"), "--model", "JSON:127.0.0.1"]
        argv += ["--speedup", f"{ARDUSUB_SPEEDUP:g}", "--defaults", "sub.parm,infante.parm"]
        argv += ["-I0", "-w", "--home", "38.6916,-9.2160,0,0"]
        process = subprocess.Popen(
            argv, cwd=scratch, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL
        )
        listener = _Listener(5760, 60.0)
        listener.start()
        navigation, link = _navigation(), ArduSubNavigationLink("tcp:127.0.0.1:5762")
    else:
        endpoint = JsonSitlEndpoint("127.0.0.1", 0, timeout_s=5.0)
        process = _echo("ardusub", endpoint.port, sim_s + 60.0, log)
        navigation = link = None
    try:
        record = run_sitl(
            endpoint, sim_s, sim=sim, start=DEFAULT_START, startup_timeout_s=60.0,
            navigation=navigation, navigation_link=link,
        )  # fmt: skip
    finally:
        if listener is not None:
            listener.done.set()
        _stop(process, log)
    return record.metadata


# ============================================================================ report
def _report(name: str, meta: dict | None, reason: str | None = None) -> float | None:
    if meta is None:
        print(f"  {name}: skipped ({reason})")
        return None
    profile = meta.get("profile")
    if not profile:
        print(f"  {name}: no lockstep step ({meta.get('stopped')}, {meta.get('end')})")
        return None
    failsafe = meta.get("silent_steps", 1 if meta.get("end") == "sitl silent" else 0)
    print(f"  {name}: {profile['real_time_factor']:.2f} x real time, {failsafe} fail-safe steps")
    for line in format_summary(profile, "    "):
        print(line)
    return profile["real_time_factor"]


def print_report(
    px4_dir: str | None,
    ardusub_dir: str | None,
    px4_sim_s: float = PX4_SIM_S,
    ardusub_sim_s: float = ARDUSUB_SIM_S,
) -> None:
    """Run and print the PX4 and ArduSub lockstep benchmarks (module docstring)."""
    scratch = Path(tempfile.mkdtemp(prefix="auvsim-bench-lockstep-"))
    print(f"lockstep benchmark (scratch {scratch}; load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())})")  # fmt: skip
    cases = (
        ("PX4", px4_dir, "AUVSIM_PX4_SITL / --px4", run_px4, "px4", PX4_RATE_HZ, px4_sim_s),
        ("ArduSub", ardusub_dir, "AUVSIM_ARDUSUB_SITL / --ardusub", run_ardusub, "ardusub",
         ARDUSUB_RATE_HZ, ardusub_sim_s),
    )  # fmt: skip
    for name, folder, where, run, peer, rate, sim_s in cases:
        print(f"{name} at {rate:g} Hz, {sim_s:g} s simulated:")
        base = _report("echo peer (auvsim's ceiling)", run("echo", sim_s, scratch))
        if not folder:
            _report(f"{name} SITL", None, f"no folder: set {where}")
            continue
        if not Path(folder).is_dir():
            _report(f"{name} SITL", None, f"{folder!r} is not a folder")
            continue
        case = scratch / peer
        case.mkdir()
        try:
            meta = run(peer, sim_s, case, Path(folder))
        except (AutopilotNotHeardError, AutopilotSilentError, FileNotFoundError) as exc:
            _report(f"{name} SITL", None, f"{exc}; its log: {case}")
            continue
        rtf = _report(f"{name} SITL", meta)
        if rtf and base:
            print(f"  ratio {name} / echo peer: {rtf / base:.3f}")
    print("(real-time factor: simulated / wall time of the lockstep steps)")
