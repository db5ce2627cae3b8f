"""Multivariate polynomials as (exponent matrix, coefficient vector), evaluated with numpy.

Two representations live here:

- :class:`Polynomial`: a sparse polynomial ``p(x) = sum_t c_t prod_i x_i^E[t, i]`` with an
  integer exponent matrix ``E`` (terms x variables) and a coefficient vector ``c``. It is
  evaluated with numpy only (no sympy at run time), converts to and from sympy for display,
  and to and from the JSON form ``[{"exponents": [...], "coef": c}, ...]``.
- :class:`HomogeneousAlgebra`: dense coefficient vectors of *homogeneous* polynomials of
  one degree in a fixed monomial basis, with cached index tables for products and partial
  derivatives, the linear vector-field operator ``zeta -> grad(zeta) . (A x)`` and its
  solver. The synthesis (:mod:`controllers.hinf_synthesis`) works in this form.

Imports nothing from :mod:`auvsim`.
"""

from __future__ import annotations

import math
from functools import cache
from itertools import combinations_with_replacement

import numpy as np

__all__ = [
    "Polynomial",
    "HomogeneousAlgebra",
    "monomials",
    "apply_linear_vector_field",
    "linear_substitution",
    "solve_linear_vector_field",
]


# ----------------------------------------------------------------------------- basis


@cache
def _binomial_table(n: int, degree: int) -> np.ndarray:
    """``T[i, s] = C(i + s, i)`` for i < n, s <= degree (int64)."""
    table = np.zeros((n, degree + 1), dtype=np.int64)
    for i in range(n):
        for s in range(degree + 1):
            table[i, s] = math.comb(i + s, i)
    return table


def _rank(exponents: np.ndarray, degree: int) -> np.ndarray:
    """Colex rank of exponent rows of total ``degree`` (combinatorial number system).

    A monomial is the d-subset ``{idx_k + k}`` of ``{0, ..., n + d - 2}`` (``idx`` its
    sorted variable indices); its colex rank ``sum_k C(idx_k + k, k + 1)`` equals, by the
    hockey-stick identity, ``sum_i C(i + S_{i+1}, i) - C(i + S_i, i)`` with
    ``S_i = sum_{l < i} alpha_l``. Pure arithmetic, no search.
    """
    n = exponents.shape[-1]
    return _partial_rank(exponents, 0, 0, degree, n)


def _partial_rank(exponents, prefix, lo: int, degree: int, n: int) -> np.ndarray:
    """``sum_{l = lo}^{lo + L - 1}`` of the rank terms, given ``prefix = S_lo`` per row.

    ``exponents`` holds the columns lo .. lo + L - 1 only.
    """
    width = exponents.shape[-1]
    flat = _binomial_table(n, degree).ravel()
    upper = np.cumsum(exponents, axis=-1)
    upper += np.asarray(prefix)[..., None] if np.ndim(prefix) else prefix
    upper += np.arange(lo, lo + width) * (degree + 1)
    return (flat[upper] - flat[upper - exponents]).sum(axis=-1)


@cache
def monomials(n: int, degree: int) -> np.ndarray:
    """Exponent rows of all monomials of total ``degree`` in ``n`` variables.

    Row r is the monomial of colex rank r (see :func:`_rank`); there are
    C(n + degree - 1, degree) rows. For degree 1 the rows are e_0, ..., e_{n-1}. Read-only.
    """
    if n < 1 or degree < 0:
        raise ValueError(f"monomials(n={n}, degree={degree}): expected n >= 1, degree >= 0")
    if degree == 0:
        out = np.zeros((1, n), dtype=np.int64)
    else:
        idx = np.array(list(combinations_with_replacement(range(n), degree)), dtype=np.int64)
        raw = np.zeros((idx.shape[0], n), dtype=np.int64)
        rows = np.repeat(np.arange(idx.shape[0]), degree)
        np.add.at(raw, (rows, idx.ravel()), 1)
        out = np.empty_like(raw)
        out[_rank(raw, degree)] = raw
    out.setflags(write=False)
    return out


class HomogeneousAlgebra:
    """Dense homogeneous polynomials in ``n`` variables up to ``max_degree``.

    A homogeneous polynomial of degree d is a coefficient vector of length
    ``size(d) = C(n + d - 1, d)`` in the basis :func:`monomials` ``(n, d)``; the basis
    index of an exponent row is computed arithmetically (:func:`_rank`), so product and
    derivative index tables are built with numpy and cached.

    Parameters
    ----------
    n : int
        Number of variables (>= 1).
    max_degree : int
        Largest degree any product may reach.
    """

    def __init__(self, n: int, max_degree: int):
        if n < 1:
            raise ValueError(f"n = {n}: expected >= 1 variables")
        if max_degree < 1:
            raise ValueError(f"max_degree = {max_degree}: expected >= 1")
        self.n = n
        self.max_degree = max_degree
        self._mul: dict[tuple[int, int], np.ndarray] = {}
        self._diff: dict[int, list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
        self._order: dict[int, np.ndarray] = {}

    # basis ------------------------------------------------------------------
    def size(self, degree: int) -> int:
        return math.comb(self.n + degree - 1, degree)

    def exponents(self, degree: int) -> np.ndarray:
        return monomials(self.n, degree)

    def rank(self, exponents: np.ndarray) -> np.ndarray:
        """Basis index of each exponent row (all rows of one total degree)."""
        exponents = np.asarray(exponents, dtype=np.int64)
        if exponents.ndim == 1:
            exponents = exponents[None, :]
        if exponents.shape[0] == 0:
            return np.zeros(0, dtype=np.int64)
        return _rank(exponents, int(exponents[0].sum()))

    # tables -----------------------------------------------------------------
    def mul_table(self, a: int, b: int) -> np.ndarray:
        """Index (size(a) x size(b)) of each product monomial in the degree a+b basis."""
        if (a, b) not in self._mul:
            if a + b > self.max_degree:
                raise ValueError(f"product degree {a + b} exceeds max_degree {self.max_degree}")
            if b >= 2:
                # x^alpha x^beta = (x^alpha x^beta') x_j with beta = beta' + e_j: two gathers
                parent, var = self._parent(b)
                inner = self.mul_table(a, b - 1)[:, parent]
                self._mul[(a, b)] = self.mul_table(a + b - 1, 1)[inner, var[None, :]]
            else:
                ea, eb = self.exponents(a), self.exponents(b)
                table = np.empty((ea.shape[0], eb.shape[0]), dtype=np.int64)
                chunk = max(1, 2_000_000 // max(1, eb.shape[0] * self.n))
                for s in range(0, ea.shape[0], chunk):
                    table[s : s + chunk] = _rank(ea[s : s + chunk, None, :] + eb[None, :, :], a + b)
                self._mul[(a, b)] = table
        return self._mul[(a, b)]

    def _parent(self, degree: int) -> tuple[np.ndarray, np.ndarray]:
        """Per degree-``degree`` monomial: index of beta - e_j in degree - 1, and j."""
        exps = self.exponents(degree)
        var = np.argmax(exps > 0, axis=1)
        lowered = exps.copy()
        lowered[np.arange(exps.shape[0]), var] -= 1
        return self.rank(lowered), var

    def diff_tables(self, degree: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Per variable i: (source index, target index in degree-1 basis, multiplier)."""
        if degree not in self._diff:
            exps = self.exponents(degree)
            tables = []
            if degree == 0:
                empty = np.zeros(0, dtype=np.int64)
                tables = [(empty, empty, np.zeros(0))] * self.n
            else:
                # every alpha with alpha_i > 0 is gamma + e_i for exactly one gamma
                shift = self.mul_table(degree - 1, 1)
                lowered = np.arange(shift.shape[0])
                for i in range(self.n):
                    src = shift[:, i]
                    tables.append((src, lowered, exps[src, i].astype(float)))
            self._diff[degree] = tables
        return self._diff[degree]

    # operations -------------------------------------------------------------
    def mul(self, ca: np.ndarray, a: int, cb: np.ndarray, b: int) -> np.ndarray:
        """Product of a degree-a and a degree-b polynomial (uses only non-zero terms)."""
        if a > b:  # one table per unordered pair of degrees
            ca, a, cb, b = cb, b, ca, a
        ia = np.flatnonzero(ca)
        ib = np.flatnonzero(cb)
        size = self.size(a + b)
        if ia.size == 0 or ib.size == 0:
            return np.zeros(size)
        full = ca.size * cb.size
        if (a, b) not in self._mul and full > 4_000_000 and ia.size * ib.size * 16 < full:
            # sparse operand and a large table: rank the few products directly, keep none
            exps = self.exponents(a)[ia][:, None, :] + self.exponents(b)[ib][None, :, :]
            idx = _rank(exps.reshape(-1, self.n), a + b)
            w = np.outer(ca[ia], cb[ib]).ravel()
            return np.bincount(idx, weights=w, minlength=size)
        table = self.mul_table(a, b)
        if ia.size * 2 > ca.size and ib.size * 2 > cb.size:
            idx, w = table, np.outer(ca, cb)
        else:
            idx = table[np.ix_(ia, ib)]
            w = np.outer(ca[ia], cb[ib])
        return np.bincount(idx.ravel(), weights=w.ravel(), minlength=size)

    def grad(self, c: np.ndarray, degree: int) -> np.ndarray:
        """Gradient of a degree-``degree`` polynomial: array (n, size(degree - 1))."""
        c = np.asarray(c)
        if degree == 0:
            return np.zeros((self.n, 1), dtype=c.dtype)
        out = np.zeros((self.n, self.size(degree - 1)), dtype=c.dtype)
        for i, (src, dst, mult) in enumerate(self.diff_tables(degree)):
            out[i, dst] = c[src] * mult
        return out

    def linear_operator(self, a_matrix: np.ndarray, degree: int, *, upper_only: bool = False):
        """Sparse matrix of ``zeta -> grad(zeta) . (A x)`` on degree-``degree`` polynomials.

        With ``upper_only`` only the entries A_ij with j > i are used.
        """
        from scipy import sparse

        rows, cols, vals = self.operator_coo(a_matrix, degree, upper_only=upper_only)
        size = self.size(degree)
        return sparse.csc_matrix((vals, (rows, cols)), shape=(size, size))

    def operator_coo(self, a_matrix: np.ndarray, degree: int, *, upper_only: bool = False):
        """(rows, cols, values) of :meth:`linear_operator`.

        The monomial x^alpha maps to sum_ij A_ij alpha_i x^(alpha - e_i + e_j); the target
        index is the product table of (alpha - e_i) with x_j, a gather, no ranking.
        """
        a_matrix = np.asarray(a_matrix)
        rows, cols, vals = [], [], []
        shift = self.mul_table(degree - 1, 1) if degree >= 1 else None
        for i, (src, dst, mult) in enumerate(self.diff_tables(degree)):
            if src.size == 0:
                continue
            for j in range(i + 1 if upper_only else 0, self.n):
                if a_matrix[i, j] == 0:
                    continue
                rows.append(shift[dst, j])
                cols.append(src)
                vals.append(mult * a_matrix[i, j])
        if not rows:
            return (
                np.zeros(0, dtype=np.int64),
                np.zeros(0, dtype=np.int64),
                np.zeros(0, dtype=a_matrix.dtype),
            )
        return np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)

    def evaluate(self, c: np.ndarray, degree: int, x: np.ndarray) -> np.ndarray:
        """Value at points ``x`` of shape (..., n)."""
        x = np.asarray(x)
        mono = np.prod(x[..., None, :] ** self.exponents(degree), axis=-1)
        return mono @ c

    def polynomial_order(self, degree: int) -> np.ndarray:
        """Permutation of the degree's basis into :class:`Polynomial`'s term order (cached)."""
        if degree not in self._order:
            e = self.exponents(degree)
            self._order[degree] = np.lexsort(tuple(-e[:, i] for i in reversed(range(self.n))))
        return self._order[degree]

    def to_polynomial(self, pieces: dict[int, np.ndarray]) -> Polynomial:
        """Sparse :class:`Polynomial` from {degree: dense coefficient vector}."""
        exps, coefs = [], []
        for degree in sorted(pieces):
            c = np.asarray(pieces[degree], dtype=float)
            order = self.polynomial_order(degree)
            c = c[order]
            nz = np.flatnonzero(c)
            exps.append(self.exponents(degree)[order[nz]])
            coefs.append(c[nz])
        if not exps:
            return Polynomial.zero(self.n)
        return Polynomial._canonical(np.concatenate(exps), np.concatenate(coefs))

    def from_polynomial(self, poly: Polynomial, degree: int) -> np.ndarray:
        """Dense degree-``degree`` part of a :class:`Polynomial`."""
        if poly.nvars != self.n:
            raise ValueError(f"polynomial has {poly.nvars} variables, expected {self.n}")
        out = np.zeros(self.size(degree))
        mask = poly.exponents.sum(axis=1) == degree
        if np.any(mask):
            np.add.at(out, self.rank(poly.exponents[mask]), poly.coefs[mask])
        return out


# ----------------------------------------------------------------------------- linear maps


def apply_linear_vector_field(
    alg: HomogeneousAlgebra, c: np.ndarray, degree: int, a_matrix: np.ndarray
) -> np.ndarray:
    """``grad(zeta) . (A x)`` for a degree-``degree`` zeta, matrix-free (cost ~ n^2 N)."""
    a_matrix = np.asarray(a_matrix)
    dtype = np.result_type(np.asarray(c), a_matrix)
    out = np.zeros(alg.size(degree), dtype=dtype)
    if degree == 0:
        return out
    s = a_matrix.T @ alg.grad(c, degree)  # s_j = sum_i A_ij d_i zeta
    shift = alg.mul_table(degree - 1, 1)
    for j in range(alg.n):
        out[shift[:, j]] += s[j]  # x_j times distinct monomials hits distinct targets
    return out


class _ShearTables:
    """Index lists of the substitution x_i -> x_i + l x_j on one degree.

    The move alpha -> alpha - t e_i + t e_j maps {alpha_i >= t} onto {alpha_j >= t}
    preserving the colex order of the basis, so the source and target index lists are
    ``flatnonzero(alpha_i >= t)`` and ``flatnonzero(alpha_j >= t)`` (checked against
    :func:`_rank` in the tests): n * degree lists serve all n (n - 1) shears.
    """

    def __init__(self, alg: HomogeneousAlgebra, degree: int):
        self.degree = degree
        exps = alg.exponents(degree)
        self.lists = []  # lists[var][t - 1] = (indices with alpha_var >= t, C(alpha_var, t))
        for var in range(exps.shape[1]):
            col = exps[:, var]
            per_t = []
            for t in range(1, degree + 1):
                idx = np.flatnonzero(col >= t)
                if idx.size == 0:
                    break
                per_t.append((idx, _binomial(col[idx], t)))
            self.lists.append(per_t)

    def apply(self, c: np.ndarray, i: int, j: int, coef) -> np.ndarray:
        if coef == 0:
            return c
        out = c.copy()
        power = 1.0
        for (src, binom), (dst, _b) in zip(self.lists[i], self.lists[j]):
            power = power * coef
            out[dst] += c[src] * (binom * power)
        return out


def _binomial(a: np.ndarray, t: int) -> np.ndarray:
    """C(a, t) for a small non-negative integer array ``a`` (float)."""
    top = int(np.max(a)) if np.size(a) else 0
    row = np.array([math.comb(k, t) for k in range(top + 1)], dtype=float)
    return row[np.asarray(a, dtype=np.int64)]


def linear_substitution(
    alg: HomogeneousAlgebra, c: np.ndarray, degree: int, m_matrix: np.ndarray, shears=None
) -> np.ndarray:
    """Coefficients of ``q(y) = p(M y)`` for a homogeneous degree-``degree`` ``p``.

    ``M = P L D U~`` (LU with partial pivoting) is applied as a variable permutation,
    n(n-1)/2 elementary shears ``x_i -> x_i + l x_j`` for L, a diagonal scaling and
    n(n-1)/2 shears for U~. A shear moves exponent from x_i to x_j with binomial weights,
    at a cost of about N (1 + degree / n) per shear instead of the N^2 of a dense symmetric
    power of M. Complex M is allowed.
    """
    from scipy.linalg import lu

    m_matrix = np.asarray(m_matrix)
    c = np.asarray(c).astype(np.result_type(np.asarray(c), m_matrix, float))
    if degree == 0:
        return c.copy()
    perm, lower, upper = lu(m_matrix)
    exps = alg.exponents(degree)
    # permutation: x = P w, x_i = w_pi(i), so the new exponent of w_pi(i) is alpha_i
    pi = np.argmax(perm, axis=1)
    new = np.zeros_like(exps)
    new[:, pi] = exps
    out = np.zeros_like(c)
    out[alg.rank(new)] = c
    c = out
    shears = shears if shears is not None else _ShearTables(alg, degree)
    n = alg.n
    for j in range(n - 1):  # L = L_1 L_2 ... L_{n-1}, L_j = I + l_j e_j^T
        for i in range(j + 1, n):
            c = shears.apply(c, i, j, lower[i, j])
    diag = np.diag(upper)
    c = c * np.prod(diag[None, :] ** exps, axis=1)
    unit_upper = upper / diag[:, None]
    for j in range(n - 1, 0, -1):  # U~ = U_n ... U_2, U_j = I + u_j e_j^T
        for i in range(j):
            c = shears.apply(c, i, j, unit_upper[i, j])
    return c


def solve_linear_vector_field(
    alg: HomogeneousAlgebra,
    rhs: np.ndarray,
    degree: int,
    a_matrix: np.ndarray,
    *,
    method: str = "auto",
    schur=None,
) -> np.ndarray:
    """Solve ``grad(zeta) . (A x) = rhs`` for a real homogeneous degree-``degree`` zeta.

    The operator's eigenvalues are the sums ``alpha . lambda(A)`` over the exponents alpha
    of the degree, so it is invertible when A is Hurwitz (Al'Brekht, Lukes).

    Parameters
    ----------
    method : {"auto", "dense", "schur"}
        ``dense``: LU of the operator matrix (C(n+d-1, d) unknowns). ``schur``: in the
        coordinates ``x = Z y`` of the complex Schur form ``A = Z T Z^H`` the operator is
        triangular (moving exponent from y_i to y_j, j > i, raises ``sum_i i alpha_i``), so
        one factorisation of A (``schur = (T, Z)``, reusable across degrees) and a
        level-by-level back substitution solve it; two linear substitutions
        (:func:`linear_substitution`) map the right side in and the solution out.
        ``auto`` uses dense up to 400 unknowns.
    """
    from scipy import linalg

    size = alg.size(degree)
    if method == "auto":
        method = "dense" if size <= 400 else "schur"
    if method == "dense":
        op = alg.linear_operator(a_matrix, degree).toarray()
        return np.linalg.solve(op, rhs)
    if method != "schur":
        raise ValueError(f"method = {method!r}: expected 'auto', 'dense' or 'schur'")
    if schur is None:
        schur = linalg.schur(np.asarray(a_matrix, dtype=complex), output="complex")
    t_matrix, z_matrix = schur
    shears = _ShearTables(alg, degree)
    r_y = linear_substitution(alg, rhs, degree, z_matrix, shears)
    c_y = _triangular_solve(alg, r_y, degree, t_matrix)
    return linear_substitution(alg, c_y, degree, z_matrix.conj().T, shears).real


def _triangular_solve(alg, rhs, degree, t_matrix):
    """Solve ``grad(zeta) . (T y) = rhs`` for upper-triangular T, level by level."""
    n = alg.n
    exps = alg.exponents(degree)
    size = exps.shape[0]
    diag = exps @ np.diag(t_matrix)
    weight = exps @ np.arange(n)
    order = np.argsort(weight, kind="stable")
    inv = np.empty_like(order)
    inv[order] = np.arange(size)
    from scipy import sparse

    rows, cols, vals = alg.operator_coo(t_matrix, degree, upper_only=True)
    off = sparse.csc_matrix((vals, (inv[rows], inv[cols])), shape=(size, size))
    r = np.asarray(rhs, dtype=complex)[order].copy()
    d = diag[order]
    w_sorted = weight[order]
    bounds = np.flatnonzero(np.diff(w_sorted)) + 1
    starts = np.concatenate([[0], bounds])
    ends = np.concatenate([bounds, [size]])
    c = np.zeros(size, dtype=complex)
    indptr = off.indptr
    for s, e in zip(starts, ends):
        c[s:e] = r[s:e] / d[s:e]
        lo, hi = indptr[s], indptr[e]
        if hi > lo:
            col = np.repeat(np.arange(s, e), np.diff(indptr[s : e + 1]))
            contrib = off.data[lo:hi] * c[col]
            idx = off.indices[lo:hi]
            r -= np.bincount(idx, weights=contrib.real, minlength=size)
            r -= 1j * np.bincount(idx, weights=contrib.imag, minlength=size)
    out = np.empty_like(c)
    out[order] = c
    return out


# ----------------------------------------------------------------------------- sparse


class Polynomial:
    """Sparse multivariate polynomial ``sum_t coefs[t] * prod_i x_i ** exponents[t, i]``.

    Immutable; terms with equal exponents are merged, zero coefficients dropped, terms
    sorted by total degree then by descending exponents.

    Parameters
    ----------
    exponents : array_like of int, shape (terms, n)
    coefs : array_like of float, shape (terms,)
    """

    __slots__ = ("exponents", "coefs", "_max_power", "_cols", "_scalar")

    def __init__(self, exponents, coefs):
        exps = np.asarray(exponents, dtype=np.int64)
        cs = np.asarray(coefs, dtype=float).ravel()
        if exps.ndim != 2 or exps.shape[0] != cs.size:
            raise ValueError(
                f"exponents shape {exps.shape} and {cs.size} coefficients: expected "
                "(terms, n) exponents and one coefficient per term"
            )
        if np.any(exps < 0):
            raise ValueError("exponents must be non-negative integers")
        if not np.all(np.isfinite(cs)):
            raise ValueError("coefficients must be finite")
        if exps.shape[0]:
            uniq, inverse = np.unique(exps, axis=0, return_inverse=True)
            summed = np.zeros(uniq.shape[0])
            np.add.at(summed, inverse.ravel(), cs)
            keep = summed != 0.0
            uniq, summed = uniq[keep], summed[keep]
            keys = tuple(-uniq[:, i] for i in reversed(range(uniq.shape[1])))
            order = np.lexsort(keys + (uniq.sum(axis=1),))
            exps, cs = uniq[order], summed[order]
        self._freeze(exps, cs)

    def _freeze(self, exponents: np.ndarray, coefs: np.ndarray) -> None:
        """Store canonical terms read-only (the object is immutable from here on)."""
        exps = np.ascontiguousarray(exponents, dtype=np.int64)
        cs = np.array(coefs, dtype=float)
        exps.setflags(write=False)
        cs.setflags(write=False)
        object.__setattr__(self, "exponents", exps)
        object.__setattr__(self, "coefs", cs)
        object.__setattr__(self, "_max_power", int(exps.max()) if exps.size else 0)
        object.__setattr__(self, "_cols", np.arange(exps.shape[1]))
        object.__setattr__(self, "_scalar", None)

    def __setattr__(self, name, value):
        raise AttributeError("Polynomial is immutable")

    @classmethod
    def _canonical(cls, exponents: np.ndarray, coefs: np.ndarray) -> Polynomial:
        """Internal: terms already distinct, non-zero, finite and in canonical order."""
        self = object.__new__(cls)
        self._freeze(exponents, coefs)
        return self

    @classmethod
    def zero(cls, n: int) -> Polynomial:
        return cls(np.zeros((0, n), dtype=np.int64), np.zeros(0))

    # properties ---------------------------------------------------------------
    @property
    def nvars(self) -> int:
        return self.exponents.shape[1]

    @property
    def degree(self) -> int:
        """Total degree (-1 for the zero polynomial)."""
        return int(self.exponents.sum(axis=1).max()) if self.coefs.size else -1

    def __len__(self) -> int:
        return self.coefs.size

    # evaluation ---------------------------------------------------------------
    def __call__(self, x):
        """Value at one point ``x`` (shape (n,), returns float) or at points (..., n)."""
        x = np.asarray(x, dtype=float)
        if x.shape[-1] != self.nvars:
            raise ValueError(f"x has {x.shape[-1]} components, expected {self.nvars}")
        if x.ndim == 1:
            # table of powers x_i^p, p = 0..max_power, one gather, one product
            powers = np.ones((self.nvars, self._max_power + 1))
            for p in range(1, self._max_power + 1):
                powers[:, p] = powers[:, p - 1] * x
            mono = powers[self._cols, self.exponents].prod(axis=1)
            return float(mono @ self.coefs)
        mono = np.prod(x[..., None, :] ** self.exponents, axis=-1)
        return mono @ self.coefs

    def scalar_evaluator(self):
        """``f(x) -> float``, the value at one point, bit for bit :meth:`__call__`'s, without
        the power table: the run loop's per-call path.

        Each monomial is the product of its variables' powers in column order, a power
        ``x**p`` as the chain ``x*x*...*x`` (the table's, exact where a factor is 1), so
        every monomial has :meth:`__call__`'s bits; they go into one preallocated buffer and
        the same ``numpy.dot`` with the coefficients sums them (its summation order is
        BLAS's, not Python's). ``x``: a sequence of ``nvars`` floats (list, tuple or array).
        Built once per polynomial (the monomials' source is generated, then compiled).
        """
        if self._scalar is None:
            object.__setattr__(self, "_scalar", _compile_evaluator(self.exponents, self.coefs))
        return self._scalar

    def coefficient(self, exponent) -> float:
        """Coefficient of one monomial (0 if absent)."""
        e = np.asarray(exponent, dtype=np.int64)
        hit = np.all(self.exponents == e, axis=1)
        return float(self.coefs[hit][0]) if np.any(hit) else 0.0

    def homogeneous(self, degree: int) -> Polynomial:
        """The terms of total degree ``degree``."""
        mask = self.exponents.sum(axis=1) == degree
        return Polynomial(self.exponents[mask], self.coefs[mask])

    def truncate(self, degree: int) -> Polynomial:
        """The terms of total degree <= ``degree``."""
        mask = self.exponents.sum(axis=1) <= degree
        return Polynomial(self.exponents[mask], self.coefs[mask])

    # algebra ------------------------------------------------------------------
    def __add__(self, other: Polynomial) -> Polynomial:
        if not isinstance(other, Polynomial):
            return NotImplemented
        if other.nvars != self.nvars:
            raise ValueError("cannot add polynomials in different numbers of variables")
        return Polynomial(
            np.vstack([self.exponents, other.exponents]),
            np.concatenate([self.coefs, other.coefs]),
        )

    def __neg__(self) -> Polynomial:
        return Polynomial(self.exponents, -self.coefs)

    def __sub__(self, other: Polynomial) -> Polynomial:
        return self + (-other)

    def __mul__(self, other) -> Polynomial:
        if isinstance(other, Polynomial):
            if other.nvars != self.nvars:
                raise ValueError("cannot multiply polynomials in different numbers of variables")
            exps = (self.exponents[:, None, :] + other.exponents[None, :, :]).reshape(
                -1, self.nvars
            )
            return Polynomial(exps, np.outer(self.coefs, other.coefs).ravel())
        return Polynomial(self.exponents, self.coefs * float(other))

    __rmul__ = __mul__

    def diff(self, i: int) -> Polynomial:
        """Partial derivative with respect to variable ``i``."""
        mask = self.exponents[:, i] > 0
        exps = self.exponents[mask].copy()
        coefs = self.coefs[mask] * exps[:, i]
        exps[:, i] -= 1
        return Polynomial(exps, coefs)

    def __eq__(self, other) -> bool:
        return (
            isinstance(other, Polynomial)
            and self.exponents.shape == other.exponents.shape
            and np.array_equal(self.exponents, other.exponents)
            and np.array_equal(self.coefs, other.coefs)
        )

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"Polynomial({len(self)} terms, {self.nvars} vars, degree {self.degree})"

    # conversions --------------------------------------------------------------
    def to_sympy(self, symbols):
        """Sympy expression in the given symbols (for display)."""
        import sympy as sp

        symbols = list(symbols)
        if len(symbols) != self.nvars:
            raise ValueError(f"{len(symbols)} symbols for {self.nvars} variables")
        return sp.Add(
            *[
                sp.Float(c) * sp.Mul(*[s ** int(e) for s, e in zip(symbols, row)])
                for row, c in zip(self.exponents, self.coefs)
            ]
        )

    @classmethod
    def from_sympy(cls, expr, symbols) -> Polynomial:
        """From a sympy expression polynomial in ``symbols`` with numeric coefficients.

        Raises
        ------
        ValueError
            If the expression is not a polynomial in the symbols or has symbolic
            coefficients.
        """
        import sympy as sp

        symbols = list(symbols)
        try:
            poly = sp.Poly(sp.sympify(expr), *symbols)
        except sp.PolynomialError as exc:
            raise ValueError(f"not a polynomial in {symbols}: {expr}") from exc
        terms = poly.terms()
        if not terms or (len(terms) == 1 and terms[0][1] == 0):
            return cls.zero(len(symbols))
        exps = np.array([t[0] for t in terms], dtype=np.int64).reshape(len(terms), len(symbols))
        try:
            coefs = np.array([float(t[1]) for t in terms])
        except TypeError as exc:
            raise ValueError(
                f"polynomial in {symbols} has non-numeric coefficients: {expr}"
            ) from exc
        return cls(exps, coefs)

    def to_json(self) -> list[dict]:
        """``[{"exponents": [...], "coef": c}, ...]`` in graded order."""
        return [
            {"exponents": [int(e) for e in row], "coef": float(c)}
            for row, c in zip(self.exponents, self.coefs)
        ]

    @classmethod
    def from_json(cls, data, nvars: int | None = None) -> Polynomial:
        """Inverse of :meth:`to_json`; ``nvars`` is needed for an empty list."""
        data = list(data)
        if not data:
            if nvars is None:
                raise ValueError("empty polynomial JSON: pass nvars")
            return cls.zero(nvars)
        try:
            exps = np.array([term["exponents"] for term in data], dtype=np.int64)
            coefs = np.array([term["coef"] for term in data], dtype=float)
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(
                'polynomial JSON: expected a list of {"exponents": [...], "coef": c}'
            ) from exc
        if exps.ndim != 2 or (nvars is not None and exps.shape[1] != nvars):
            raise ValueError(f"polynomial JSON: exponent rows of unequal length or != {nvars}")
        return cls(exps, coefs)


def _compile_evaluator(exponents: np.ndarray, coefs: np.ndarray):
    """The function of :meth:`Polynomial.scalar_evaluator` for these terms."""
    n = exponents.shape[1]
    names = [f"x{i}" for i in range(n)]

    def power(i: int, p: int) -> str:
        return "(" + "*".join([names[i]] * p) + ")"

    monomials = [
        "*".join(power(i, int(p)) for i, p in enumerate(row) if p) or "1.0" for row in exponents
    ]
    source = (
        f"def evaluate(x):\n    {', '.join(names)}, = x\n"
        f"    buffer[:] = ({', '.join(monomials)},)\n    return float(dot(buffer, coefs))\n"
    )
    scope = {"buffer": np.empty(len(monomials)), "coefs": coefs, "dot": np.dot}
    exec(compile(source, "<polynomial evaluator>", "exec"), scope)
    return scope["evaluate"]
