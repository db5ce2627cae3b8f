"""One test in an interpreter of its own, for tests that measure their own process (the
soak's memory) or whose real-time clients must not share the suite's process with what
earlier tests left running (CI's full run: 660 MB resident, a MAVSDK upload timing out
there and never alone)."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

#: Set in the child: the test's body runs there.
CHILD_ENV = "AUVSIM_TEST_IN_FRESH_PROCESS"


def in_fresh_process(request, timeout_s: float = 1800.0) -> bool:
    """True in the child (run the body). In the suite's process: run this test alone in a
    new interpreter, show its output, fail with it if it failed, skip if it skipped, and
    return False (the body is not run twice)."""
    if os.environ.get(CHILD_ENV):
        return True
    command = [sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider",
               "-rs", request.node.nodeid]  # fmt: skip
    proc = subprocess.run(
        command,
        cwd=request.config.rootpath,
        env={**os.environ, CHILD_ENV: "1"},
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )
    output = proc.stdout[-6000:] + proc.stderr[-2000:]
    print(output)
    if proc.returncode == 0 and " skipped" in proc.stdout and " passed" not in proc.stdout:
        pytest.skip(f"skipped in its own process: {proc.stdout.strip().splitlines()[-1]}")
    assert proc.returncode == 0 and re.search(r"\b1 passed\b", proc.stdout), output
    return False
