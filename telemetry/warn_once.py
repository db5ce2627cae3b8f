"""One warning, then silence: how a sink or a bridge degrades without stopping the run.

Imports nothing from :mod:`auvsim`. The MAVLink link (an unreachable peer), the PX4 HIL
bridge (a silent autopilot) and the rerun sink (no viewer) each warn once through a
:class:`WarnOnce`, pointing at the caller's code (:func:`caller_stacklevel`).
"""

from __future__ import annotations

import os
import sys
import warnings

#: Frames in these folders are skipped, so that a warning names the caller's line.
_INTERNAL_PATHS = (os.path.dirname(os.path.abspath(__file__)),)
_INTERNAL_PACKAGES = (f"{os.sep}pymavlink{os.sep}",)


def _internal(filename: str) -> bool:
    return filename.startswith(_INTERNAL_PATHS) or any(p in filename for p in _INTERNAL_PACKAGES)


def caller_stacklevel() -> int:
    """``warnings.warn`` stacklevel of the first frame outside :mod:`telemetry` and pymavlink
    (counted from the function that calls this one)."""
    frame, level = sys._getframe(1), 1
    while frame is not None and _internal(frame.f_code.co_filename):
        frame, level = frame.f_back, level + 1
    return level


class WarnOnce:
    """Issue the first warning given, drop the others (:attr:`warned` says if one was)."""

    def __init__(self):
        self.warned = False

    def __call__(self, message: str, category: type[Warning]) -> None:
        if not self.warned:
            self.warned = True
            warnings.warn(message, category, stacklevel=caller_stacklevel())
