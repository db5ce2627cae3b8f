"""Fixtures of the real-autopilot tests: the SITL builds that AUVSIM_PX4_SITL (a folder with
bin/px4 and etc/), AUVSIM_PX4_FULL_SITL (the same with PX4's default modules, fixed wing
among them) and AUVSIM_ARDUSUB_SITL (a folder with ardusub and sub.parm) point at (a test
that asks for one is skipped, with the reason, when its variable is unset or not a folder;
``.ci/run`` sets them when ../shared/autopilots/ has the builds), and the boot helpers of
:mod:`tests.telemetry.autopilots.sitl_helpers` bound to them and to the test's tmp_path."""

from __future__ import annotations

import functools
import os
from pathlib import Path

import pytest

from tests.telemetry.autopilots import sitl_helpers


def _sitl_build(var: str, what: str) -> Path:
    path = os.environ.get(var)
    if not path:
        pytest.skip(f"{var} is not set (path to the {what} SITL build); see .ci/run")
    if not Path(path).is_dir():
        pytest.skip(f"{var} = {path!r} is not a folder")
    return Path(path)


@pytest.fixture
def px4_sitl() -> Path:
    """The PX4 SITL build (AUVSIM_PX4_SITL); skips the test without it."""
    return _sitl_build("AUVSIM_PX4_SITL", "PX4")


@pytest.fixture
def px4_full_sitl() -> Path:
    """The PX4 SITL build with the upstream default modules, fixed wing among them
    (AUVSIM_PX4_FULL_SITL, ``../shared/autopilots/px4-full``); skips the test without it."""
    return _sitl_build("AUVSIM_PX4_FULL_SITL", "PX4 (default modules, px4-full)")


@pytest.fixture
def ardusub_sitl() -> Path:
    """The ArduSub SITL build (AUVSIM_ARDUSUB_SITL); skips the test without it."""
    return _sitl_build("AUVSIM_ARDUSUB_SITL", "ArduSub")


@pytest.fixture
def boot_px4(px4_sitl, tmp_path):
    """``boot_px4(hil_args, attitude_hz=20, params=None)``: :func:`sitl_helpers.boot_px4` on
    the PX4 build, in this test's tmp_path (a context manager of a ``Session``)."""
    return functools.partial(sitl_helpers.boot_px4, px4_sitl, tmp_path)


@pytest.fixture
def boot_ardusub(ardusub_sitl, tmp_path):
    """``boot_ardusub(scenario, sitl_args, mode=0, ...)``: :func:`sitl_helpers.boot_ardusub`
    on the ArduSub build, in this test's tmp_path (a context manager of a ``Session``)."""
    return functools.partial(sitl_helpers.boot_ardusub, ardusub_sitl, tmp_path)


def _flier(boot, **boot_kwargs):
    def fly(hil_args, body, params=None, attitude_hz=20, wait_s=240.0):
        marks = {}
        with boot(hil_args, attitude_hz=attitude_hz, params=params, **boot_kwargs) as run:
            body(run.gcs, marks, run.autopilot)
            record = run.finished(wait_s)
        return record, run.gcs, marks

    return fly


@pytest.fixture
def fly_px4(boot_px4):
    """``fly_px4(hil_args, body, params=None, attitude_hz=20, wait_s=240)``: boot PX4 and
    auvsim (:func:`sitl_helpers.boot_px4`), let ``body(gcs, marks, px4)`` fly them, give
    auvsim ``wait_s`` [s] to end with exit status 0; returns (record, gcs, marks)."""
    return _flier(boot_px4)


@pytest.fixture
def fly_px4_missions(px4_full_sitl, tmp_path):
    """``fly_px4`` on the px4-full build with the mission airframe 22002 (fixed-wing
    guidance; docs/px4.md "Missions")."""
    from telemetry.autopilots import PX4_MISSION_AUTOSTART

    boot = functools.partial(sitl_helpers.boot_px4, px4_full_sitl, tmp_path)
    return _flier(boot, autostart=PX4_MISSION_AUTOSTART)
