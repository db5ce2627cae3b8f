"""Every test runs with a cache directory of its own session (synthesis results and the
native hydrodynamics build), never the user's ``~/.cache/auvsim``."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def session_cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("auvsim-cache")


@pytest.fixture(autouse=True)
def isolated_cache(session_cache_dir, monkeypatch):
    """``$AUVSIM_CACHE_DIR`` for this test (tests may point it elsewhere themselves)."""
    monkeypatch.setenv("AUVSIM_CACHE_DIR", str(session_cache_dir))
    return session_cache_dir
