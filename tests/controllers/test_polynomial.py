"""Index tables of the dense homogeneous algebra against direct ranking and sparse algebra."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.polynomial import (
    HomogeneousAlgebra,
    _rank,
    apply_linear_vector_field,
    solve_linear_vector_field,
)


@pytest.mark.parametrize(("a", "b"), [(1, 1), (1, 3), (2, 3), (3, 2), (2, 4)])
def test_product_table_equals_ranking_the_summed_exponents(a, b):
    alg = HomogeneousAlgebra(4, 6)
    summed = alg.exponents(a)[:, None, :] + alg.exponents(b)[None, :, :]
    np.testing.assert_array_equal(alg.mul_table(a, b), _rank(summed, a + b))


def test_dense_product_gradient_and_operator_match_sparse_algebra():
    rng = np.random.default_rng(3)
    alg = HomogeneousAlgebra(3, 6)
    ca, cb = rng.normal(size=alg.size(2)), rng.normal(size=alg.size(3))
    pa, pb = alg.to_polynomial({2: ca}), alg.to_polynomial({3: cb})
    product = alg.to_polynomial({5: alg.mul(ca, 2, cb, 3)})
    x = rng.normal(size=(5, 3))
    np.testing.assert_allclose(product(x), pa(x) * pb(x), rtol=1e-12)
    grad = alg.grad(cb, 3)
    for i in range(3):
        np.testing.assert_allclose(alg.to_polynomial({2: grad[i]})(x), pb.diff(i)(x))
    a_matrix = rng.normal(size=(3, 3)) - 3 * np.eye(3)
    op = alg.linear_operator(a_matrix, 3) @ cb
    np.testing.assert_allclose(op, apply_linear_vector_field(alg, cb, 3, a_matrix), atol=1e-12)
    back = solve_linear_vector_field(alg, op, 3, a_matrix, method="schur")
    np.testing.assert_allclose(back, cb, atol=1e-10)
