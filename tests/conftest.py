"""Fixtures of the whole suite: every test runs with a cache directory of its own session
(synthesis results and the native hydrodynamics build), never the user's
``~/.cache/auvsim``; the shipped vehicle model; a state row to fill in."""

from __future__ import annotations

import pytest

from auvsim.physics.vehicle import load_vehicle
from telemetry.record import STATE_CHANNELS


@pytest.fixture(scope="session")
def session_cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("auvsim-cache")


@pytest.fixture(autouse=True)
def isolated_cache(session_cache_dir, monkeypatch):
    """``$AUVSIM_CACHE_DIR`` for this test (tests may point it elsewhere themselves)."""
    monkeypatch.setenv("AUVSIM_CACHE_DIR", str(session_cache_dir))
    return session_cache_dir


@pytest.fixture(scope="module")
def vehicle():
    """The shipped INFANTE model (``load_vehicle()``), one per test module."""
    return load_vehicle()


@pytest.fixture(scope="module")
def params():
    """The shipped model's hydrodynamic parameters (``load_vehicle().params``), one per test
    module."""
    return load_vehicle().params


@pytest.fixture
def make_row():
    """``make_row(**channels)``: a state row (every ``STATE_CHANNELS`` name) of zeros, with
    ``channels`` set."""

    def make(**channels) -> dict:
        row = dict.fromkeys(STATE_CHANNELS, 0.0)
        row.update(channels)
        return row

    return make
