"""Timing of the NHSF synthesis per Taylor order (``auvsim bench --synthesis``).

Printed, never asserted. Cases: the 3-state steering model (cold: sympy model built and
expanded, algebra tables cleared; warm: the numeric synthesis again with the tables
cached; cache: a disk-cache hit through :func:`controllers.nhsf.synthesize_plane`) and
random 6- and 12-state polynomial plants (numeric, built without sympy).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from functools import partial

import numpy as np
import sympy  # noqa: F401  (imported here so that 'cold' below excludes the import)

from controllers import hinf_synthesis, polynomial
from controllers.hinf_synthesis import (
    PolynomialModel,
    gamma_min,
    linear_part,
    synthesize,
    taylor_model,
)
from controllers.nhsf import synthesize_plane
from controllers.planes import steering_model
from controllers.polynomial import Polynomial

ORDERS = tuple(range(1, 8))


def _clear_tables() -> None:
    hinf_synthesis._algebra.cache_clear()
    polynomial.monomials.cache_clear()
    polynomial._binomial_table.cache_clear()


def random_model(n: int, order: int, seed: int = 0, inputs: int = 2) -> PolynomialModel:
    """A random plant: linear part with spectrum shifted to max Re = +0.2 (unstable),
    3 quadratic and 3 cubic drift terms per state, ``inputs`` columns of g2 with linear
    terms, one constant g1 column; unit weights."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, n)) / np.sqrt(n)
    a -= (np.max(np.linalg.eigvals(a).real) - 0.2) * np.eye(n)
    eye = np.eye(n, dtype=np.int64)
    zero = np.zeros((1, n), dtype=np.int64)
    f = []
    for i in range(n):
        exps = [eye[j] for j in range(n)]
        coefs = list(a[i])
        for degree in (2, 3):
            for _ in range(3):
                e = np.zeros(n, dtype=np.int64)
                np.add.at(e, rng.integers(0, n, size=degree), 1)
                exps.append(e)
                coefs.append(rng.normal() * 0.3)
        f.append(Polynomial(np.array(exps), coefs))
    g2 = tuple(
        tuple(
            Polynomial(
                np.vstack([zero, eye[rng.integers(n)][None, :]]),
                [rng.normal(), 0.1 * rng.normal()],
            )
            for _ in range(inputs)
        )
        for _ in range(n)
    )
    g1 = tuple((Polynomial(zero, [0.1 * rng.normal()]),) for _ in range(n))
    h1 = tuple(Polynomial(eye[i : i + 1], [1.0]) for i in range(n))
    return PolynomialModel(
        f=tuple(f),
        g1=g1,
        g2=g2,
        h1=h1,
        chi=np.eye(inputs),
        state_names=tuple(f"x{i}" for i in range(n)),
        order=order,
    )


def sympy_import_s() -> float:
    """Wall time of ``import sympy`` in a fresh interpreter [s]."""
    code = "import time; t = time.perf_counter(); import sympy; print(time.perf_counter() - t)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    return float(out.stdout.strip() or "nan")


def steering_times(params, orders=ORDERS, repeats: int = 3) -> list[dict]:
    """Per order: cold, warm and cache-hit synthesis times of the steering plane [s]."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for q in orders:
            _clear_tables()
            start = time.perf_counter()
            plane = steering_model(params)
            model = taylor_model(
                plane.f,
                plane.g1,
                plane.g2,
                plane.symbols,
                q,
                state_weights=plane.state_weights,
                control_weights=plane.wsu,
            )
            synthesize(model, 1.0, q)
            cold = time.perf_counter() - start
            warm = min(_timed(partial(synthesize, model, 1.0, q)) for _ in range(repeats))
            old = os.environ.get("AUVSIM_CACHE_DIR")
            os.environ["AUVSIM_CACHE_DIR"] = tmp  # a private cache, removed afterwards
            try:
                job = partial(synthesize_plane, plane, params, order=q, gamma=1.0)
                job()
                hit = min(_timed(job) for _ in range(repeats))
            finally:
                if old is None:
                    os.environ.pop("AUVSIM_CACHE_DIR", None)
                else:
                    os.environ["AUVSIM_CACHE_DIR"] = old
            rows.append({"order": q, "cold_s": cold, "warm_s": warm, "cache_hit_s": hit})
    return rows


def random_times(n: int, orders=ORDERS, seed: int = 0) -> list[dict]:
    """Per order: cold (tables cleared) and warm numeric synthesis of a random plant [s].

    gamma is twice the plant's gamma_min (at least 1)."""
    rows = []
    model = random_model(n, max(orders), seed)
    gamma = 2.0 * max(0.5, gamma_min(*linear_part(model)))
    for q in orders:
        _clear_tables()
        cold = _timed(partial(synthesize, model, gamma, q))
        warm = _timed(partial(synthesize, model, gamma, q))
        unknowns = polynomial.HomogeneousAlgebra(n, q + 1).size(q + 1)
        rows.append({"order": q, "cold_s": cold, "warm_s": warm, "unknowns": unknowns})
    return rows


def _timed(function) -> float:
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


def _print_table(header: str, rows: list[dict], columns: list[tuple[str, str]]) -> None:
    """One row per order: ``columns`` (key, format) then the warm time's growth ratio."""
    print(header)
    previous = None
    for row in rows:
        ratio = "" if previous is None else f"{row['warm_s'] / previous:8.2f}"
        print("  " + "  ".join(format(row[key], fmt) for key, fmt in columns) + f"     {ratio}")
        previous = row["warm_s"]


def print_report(params) -> None:
    """Run every case and print times and growth ratios."""
    print(f"import sympy (fresh interpreter): {sympy_import_s():.3f} s (not in 'cold' below)")
    print("steering, 3 states (goals: q=2 cold < 0.5 s, q=7 < 1 s)")
    _print_table(
        "   q    cold [s]    warm [s]   cache hit [s]   warm ratio q/q-1",
        steering_times(params),
        [("order", "2d"), ("cold_s", "10.4f"), ("warm_s", "10.4f"), ("cache_hit_s", "12.4f")],
    )
    for n in (6, 12):
        goal = " (goal: q=7 < 5 s)" if n == 12 else ""
        print(f"random polynomial plant, {n} states, 2 inputs, gamma = 2 gamma_min{goal}")
        _print_table(
            "   q   unknowns V[q+1]    cold [s]    warm [s]   warm ratio q/q-1",
            random_times(n),
            [("order", "2d"), ("unknowns", "14d"), ("cold_s", "10.4f"), ("warm_s", "10.4f")],
        )
