"""On-disk cache of synthesis results, keyed by a hash of every input.

One JSON file per key in ``$AUVSIM_CACHE_DIR`` (default ``~/.cache/auvsim``, the same
convention as the native hydrodynamics build), under ``synthesis/``. The key hashes a
canonical JSON of the inputs (plane, every model coefficient, speed, weights, gamma,
order) and of the synthesis code itself (:func:`source_digest` of
:data:`SYNTHESIS_SOURCES`, as the native build hashes its C source), so a changed model,
setting or algorithm is a different file and is synthesised afresh. A file that cannot be
read back is reported with a warning and treated as a miss (then overwritten).
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import tempfile
import warnings
from pathlib import Path

__all__ = ["SYNTHESIS_SOURCES", "cache_dir", "cache_key", "load", "source_digest", "store"]

#: The modules whose code decides a synthesis result (the sympy plane models, the Taylor
#: expansion and HJI solve, the polynomial algebra, the runtime law's wrapper).
SYNTHESIS_SOURCES = tuple(
    Path(__file__).resolve().parent / name
    for name in ("hinf_synthesis.py", "planes.py", "polynomial.py", "nhsf.py")
)


def source_digest(sources=None) -> str:
    """Hex digest of the synthesis code (default :data:`SYNTHESIS_SOURCES`)."""
    return _digest(tuple(sources or SYNTHESIS_SOURCES))


@functools.lru_cache(maxsize=8)
def _digest(sources: tuple[Path, ...]) -> str:
    sha = hashlib.sha256()
    for path in sources:
        sha.update(Path(path).read_bytes())
    return sha.hexdigest()[:32]


def cache_dir() -> Path:
    """``$AUVSIM_CACHE_DIR/synthesis`` (default ``~/.cache/auvsim/synthesis``)."""
    root = os.environ.get("AUVSIM_CACHE_DIR") or str(Path.home() / ".cache" / "auvsim")
    return Path(root) / "synthesis"


def cache_key(inputs: dict) -> str:
    """Hex digest of the canonical JSON of ``inputs`` (floats by ``repr``, exact)."""
    text = json.dumps(inputs, sort_keys=True, separators=(",", ":"), default=_default)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def _default(obj):
    if hasattr(obj, "tolist"):
        return obj.tolist()
    raise TypeError(f"cache key: cannot hash {type(obj).__name__}")


def path_for(key: str, directory: Path | None = None) -> Path:
    return (directory or cache_dir()) / f"nhsf_{key}.json"


def load(key: str, directory: Path | None = None) -> dict | None:
    """The stored dict for ``key``, or None on a miss or an unreadable file (warned)."""
    path = path_for(key, directory)
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
        if not isinstance(data, dict) or data.get("key") != key or "result" not in data:
            raise ValueError("not a synthesis cache entry for this key")
        return data["result"]
    except (OSError, ValueError) as exc:
        warnings.warn(f"synthesis cache {path}: unreadable ({exc}); re-synthesising", stacklevel=2)
        return None


def store(key: str, result: dict, inputs: dict, directory: Path | None = None) -> Path:
    """Write atomically (temporary file + rename); returns the path."""
    path = path_for(key, directory)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = json.dumps({"key": key, "inputs": inputs, "result": result}, default=_default)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp_", suffix=".json")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(payload)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
