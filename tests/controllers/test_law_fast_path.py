"""The NHSF law's per-call path gives, bit for bit, what the power-table path gives.

:meth:`controllers.polynomial.Polynomial.scalar_evaluator` (what :class:`NHSFController`
and :class:`AugmentedNHSFController` call every control step) against
:meth:`Polynomial.__call__` (the power table, one gather, one product, one dot), at many
states: random scales, yaw errors at the wrap edges, states on both sides of the fin
limit, and non-finite ones; laws of 3 to 35 terms (BLAS's dot sums 16 terms or more in
another order than a plain loop, so both paths must hand it the same monomials).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers import nhsf
from controllers.angles import wrap_angle
from controllers.base import saturate
from controllers.polynomial import Polynomial


def _same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


def _reference(law: nhsf.NHSFController, x) -> float:
    """The command by the power-table path: ``sat(u(x with its angle wrapped))``."""
    x = np.array(x, dtype=float)
    if law.yaw_index is not None:
        x[law.yaw_index] = wrap_angle(float(x[law.yaw_index]))
    return saturate(law.law(x), law.limit_rad)


def _states(n: int, law: nhsf.NHSFController, rng) -> np.ndarray:
    """Random states at scales 1e-6..10, yaw errors at +-pi, and states just inside and
    outside the fin limit along random rays (bisected onto |u| = limit)."""
    rows = [rng.normal(size=(2000, n)) * 10.0 ** rng.uniform(-6, 1, size=(2000, 1))]
    if law.yaw_index is not None:
        edges = np.tile(rng.normal(size=(1, n)) * 0.01, (6, 1))
        edges[:, law.yaw_index] = [math.pi, -math.pi, math.pi + 1e-15, -math.pi - 1e-15,
                                   np.nextafter(math.pi, 4), 3 * math.pi]  # fmt: skip
        rows.append(edges)
    for direction in rng.normal(size=(40, n)):
        lo, hi = 0.0, 1.0
        while abs(law.law(hi * direction)) < law.limit_rad and hi < 1e6:
            hi *= 2
        for _ in range(60):  # bisect onto the saturation edge
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if abs(law.law(mid * direction)) < law.limit_rad else (lo, mid)
        rows.append(np.array([lo * direction, hi * direction]))
    special = np.zeros((3, n))
    special[0, 0], special[1, 0], special[2, 0] = math.nan, math.inf, -math.inf
    rows.append(special)
    return np.vstack(rows)


LAWS = [("steering", 1), ("steering", 2), ("steering", 3), ("diving", 2), ("diving", 3)]


@pytest.mark.parametrize(("plane", "order"), LAWS)
def test_nhsf_command_is_the_power_table_path_bit_for_bit(params, plane, order):
    factory = nhsf.steering_controller if plane == "steering" else nhsf.diving_controller
    law = factory(params, order=order, fin_limit_rad=math.radians(20))
    states = _states(law.law.nvars, law, np.random.default_rng(order))
    with np.errstate(invalid="ignore"):  # the non-finite states
        fast = [law(0.0, x) for x in states]
        reference = [_reference(law, x) for x in states]
    mismatches = [(x, f, r) for x, f, r in zip(states, fast, reference) if not _same(f, r)]
    assert not mismatches, mismatches[:3]
    saturated = sum(abs(r) == law.limit_rad for r in reference)
    assert 40 <= saturated < len(states) - 1000  # both sides of the limit were visited
    assert law(0.0, list(states[0])) == fast[0]  # a list works as an array does


def test_scalar_evaluator_equals_the_power_table_for_random_polynomials():
    rng = np.random.default_rng(7)
    for terms in (1, 5, 15, 16, 17, 35):
        exponents = rng.integers(0, 4, size=(terms, 4))
        exponents[0] = 0  # a constant term
        poly = Polynomial(exponents, rng.normal(size=terms) * 10.0 ** rng.uniform(-3, 3, terms))
        evaluate = poly.scalar_evaluator()
        for x in rng.normal(size=(500, 4)) * 10.0 ** rng.uniform(-3, 2, size=(500, 1)):
            assert evaluate(x) == poly(x)
        assert evaluate is poly.scalar_evaluator()  # built once


def test_the_fast_path_still_rejects_a_state_of_the_wrong_size(params):
    law = nhsf.steering_controller(params)
    with pytest.raises(ValueError, match="x has 4 components, expected 3"):
        law(0.0, [0.0, 0.0, 0.0, 0.0])


def test_augmented_law_uses_the_same_bits(params):
    law = nhsf.steering_controller(params, integral=True)
    assert isinstance(law, nhsf.AugmentedNHSFController)
    rng = np.random.default_rng(3)
    for z in rng.normal(size=(500, law.law.nvars)) * 0.3:
        assert law._evaluate(z) == float(law.law(z))
