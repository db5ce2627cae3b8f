"""Nonlinear H-infinity state feedback by Taylor series (paper §3, eqs. 11-25; Al'Brekht).

Plant (control affine, polynomial after Taylor expansion to order q about an equilibrium)::

    x_dot = f(x) + g1(x) w + g2(x) u,      p = [h1(x); l12 u],   chi = l12^T l12 > 0

The storage function V(x) = V[2] + V[3] + ... + V[q+1] solves the HJI equation (19)::

    HJI(x) = V_x f + h1^T h1 - u^T chi u + gamma^2 w^T w = 0,
    u = -1/2 chi^-1 g2^T V_x  (17),      w = 1/(2 gamma^2) g1^T V_x  (18)

degree by degree:

- degree 2: V[2] = x^T Theta x with Theta the stabilising solution of the game Riccati
  equation (28) ``F^T T + T F + T (gamma^-2 G1 G1^T - G2 chi^-1 G2^T) T + H^T H = 0``;
- degree k+1 >= 3: ``grad(V[k+1]) . (A_cl x) = -rhs[k+1]`` with ``A_cl = F + G1 K_w + G2 K_u``
  (the closed loop under the worst-case disturbance) and ``rhs`` the degree-(k+1) part of
  the HJI built from V[2..k] (eq. 24 generalised). The terms of u[k], w[k] that hold
  V[k+1] cancel at this degree (the saddle-point condition), so the right side uses only
  known terms. The linear operator is solved numerically on the monomial basis of the
  degree, with one complex Schur factorisation of A_cl reused for every degree
  (:func:`controllers.polynomial.solve_linear_vector_field`).

Everything here is numpy/scipy; sympy is used only to expand a symbolic model
(:func:`taylor_model`) and for display. Imports nothing from :mod:`auvsim`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy import linalg

from controllers.polynomial import (
    HomogeneousAlgebra,
    Polynomial,
    apply_linear_vector_field,
    solve_linear_vector_field,
)

__all__ = [
    "SynthesisError",
    "PolynomialModel",
    "SynthesisResult",
    "taylor_model",
    "synthesize",
    "solve_game_riccati",
    "gamma_min",
    "linear_part",
]


class SynthesisError(ValueError):
    """A synthesis input is invalid or the problem has no solution; the message says why."""


# ----------------------------------------------------------------------------- model


@dataclass(frozen=True)
class PolynomialModel:
    """A control-affine polynomial plant and its penalty, numeric.

    Attributes
    ----------
    f : tuple of n Polynomial
        Drift, f(0) = 0.
    g1 : tuple of n tuples of r Polynomial
        Disturbance input matrix g1(x) (n x r).
    g2 : tuple of n tuples of m Polynomial
        Control input matrix g2(x) (n x m).
    h1 : tuple of s Polynomial
        State part of the penalty, h1(0) = 0.
    chi : numpy.ndarray, shape (m, m)
        ``l12^T l12``, symmetric positive definite.
    state_names : tuple of str
        Names of the state components (deviation from the operating point).
    order : int
        Taylor order q the model was expanded to (f, h1 to degree q, g to degree q - 1).
    """

    f: tuple
    g1: tuple
    g2: tuple
    h1: tuple
    chi: np.ndarray
    state_names: tuple
    order: int

    @property
    def n(self) -> int:
        return len(self.f)

    @property
    def n_disturbances(self) -> int:
        return len(self.g1[0])

    @property
    def n_inputs(self) -> int:
        return len(self.g2[0])

    def to_dict(self) -> dict:
        """JSON-ready form (see :meth:`from_dict`)."""
        return {
            "f": [p.to_json() for p in self.f],
            "g1": [[p.to_json() for p in row] for row in self.g1],
            "g2": [[p.to_json() for p in row] for row in self.g2],
            "h1": [p.to_json() for p in self.h1],
            "chi": np.asarray(self.chi).tolist(),
            "state_names": list(self.state_names),
            "order": self.order,
        }

    @classmethod
    def from_dict(cls, data: dict) -> PolynomialModel:
        n = len(data["state_names"])

        def poly(j):
            return Polynomial.from_json(j, n)

        return cls(
            f=tuple(poly(p) for p in data["f"]),
            g1=tuple(tuple(poly(p) for p in row) for row in data["g1"]),
            g2=tuple(tuple(poly(p) for p in row) for row in data["g2"]),
            h1=tuple(poly(p) for p in data["h1"]),
            chi=np.array(data["chi"], dtype=float),
            state_names=tuple(data["state_names"]),
            order=int(data["order"]),
        )


def linear_part(model: PolynomialModel):
    """(F, G1, G2, H^T H, chi): the linearisation that the Riccati equation (28) uses."""
    n = model.n
    eye = np.eye(n, dtype=np.int64)
    zero = np.zeros(n, dtype=np.int64)
    f_mat = np.array([[p.coefficient(e) for e in eye] for p in model.f])
    g1 = np.array([[p.coefficient(zero) for p in row] for row in model.g1])
    g2 = np.array([[p.coefficient(zero) for p in row] for row in model.g2])
    h_mat = np.array([[p.coefficient(e) for e in eye] for p in model.h1])
    return f_mat, g1, g2, h_mat.T @ h_mat, np.asarray(model.chi, dtype=float)


def _check_order(order) -> int:
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 1:
        raise SynthesisError(f"order q = {order!r}: expected an integer >= 1 (1 = linear H-inf)")
    return int(order)


def _positive_weights(name: str, values, count: int) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(values, dtype=float))
    if arr.size == 1 and count > 1:
        arr = np.full(count, float(arr[0]))
    if arr.shape != (count,):
        raise SynthesisError(f"{name} = {values!r}: expected {count} weight(s)")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise SynthesisError(f"{name} = {values!r}: every weight must be finite and > 0")
    return arr


def taylor_model(
    f,
    g1,
    g2,
    symbols,
    order: int,
    *,
    state_weights=None,
    h1=None,
    control_weights=1.0,
    operating_point=None,
    state_names=None,
) -> PolynomialModel:
    """Expand a sympy plant to Taylor order ``order`` about an equilibrium.

    Parameters
    ----------
    f : sequence of n sympy expressions
        Drift in ``symbols``; must vanish at the operating point.
    g1, g2 : n x r and n x m sympy matrices (or nested sequences)
        Disturbance and control input matrices.
    symbols : sequence of n sympy symbols
        The state.
    order : int
        Taylor order q >= 1: f and h1 to degree q, g1 and g2 to degree q - 1.
    state_weights : sequence of n float > 0, optional
        Diagonal penalty h1(x) = diag(W_s) (x - x0) (paper eq. 8). Default all 1.
    h1 : sequence of sympy expressions, optional
        A general state penalty instead of ``state_weights``.
    control_weights : float or sequence of m float > 0
        W_su: chi = diag(W_su^2).
    operating_point : sequence of n float, optional
        Equilibrium x0 (default the origin); the model is in the deviation x - x0.
    state_names : sequence of str, optional
        Default the symbol names.

    Raises
    ------
    SynthesisError
        q < 1, a weight <= 0, shapes that disagree, f(x0) != 0, or a model that is not
        analytic at x0.
    """
    import sympy as sp

    order = _check_order(order)
    symbols = list(symbols)
    n = len(symbols)
    f = list(sp.Matrix(f))
    g1m, g2m = sp.Matrix(g1), sp.Matrix(g2)
    if g1m.shape[0] != n and g1m.shape[1] == n and g1m.shape[0] == 1:
        g1m = g1m.T
    if g2m.shape[0] != n and g2m.shape[1] == n and g2m.shape[0] == 1:
        g2m = g2m.T
    if len(f) != n or g1m.shape[0] != n or g2m.shape[0] != n:
        raise SynthesisError(
            f"model shapes: f has {len(f)} rows, g1 {g1m.shape}, g2 {g2m.shape}; expected "
            f"{n} rows (one per state symbol)"
        )
    m = g2m.shape[1]
    if m < 1:
        raise SynthesisError("g2 has no columns: expected at least one control input")
    x0 = np.zeros(n) if operating_point is None else np.asarray(operating_point, dtype=float)
    if x0.shape != (n,) or not np.all(np.isfinite(x0)):
        raise SynthesisError(f"operating_point = {operating_point!r}: expected {n} finite values")
    wsu = _positive_weights("control weight W_su", control_weights, m)
    if h1 is None:
        ws = _positive_weights(
            "state weights W_s", np.ones(n) if state_weights is None else state_weights, n
        )
        h_polys = tuple(Polynomial(np.eye(n, dtype=np.int64)[i : i + 1], [ws[i]]) for i in range(n))
    else:
        if state_weights is not None:
            raise SynthesisError("give either state_weights or h1, not both")
        h_polys = tuple(
            _expand(e, symbols, x0, 1, order, f"h1[{i}]") for i, e in enumerate(sp.Matrix(h1))
        )
    f_polys = tuple(_expand(e, symbols, x0, 1, order, f"f[{i}]") for i, e in enumerate(f))
    g1_polys = tuple(
        tuple(
            _expand(g1m[i, j], symbols, x0, 0, order - 1, f"g1[{i},{j}]")
            for j in range(g1m.shape[1])
        )
        for i in range(n)
    )
    g2_polys = tuple(
        tuple(_expand(g2m[i, j], symbols, x0, 0, order - 1, f"g2[{i},{j}]") for j in range(m))
        for i in range(n)
    )
    names = tuple(state_names) if state_names is not None else tuple(str(s) for s in symbols)
    if g1m.shape[1] == 0:
        g1_polys = tuple((Polynomial.zero(n),) for _ in range(n))
    return PolynomialModel(
        f=f_polys,
        g1=g1_polys,
        g2=g2_polys,
        h1=h_polys,
        chi=np.diag(wsu**2),
        state_names=names,
        order=order,
    )


def _expand(expr, symbols, x0, lowest: int, highest: int, name: str) -> Polynomial:
    """Taylor polynomial of ``expr`` in ``xi = x - x0``, degrees ``0..highest``.

    Degrees below ``lowest`` must vanish (f(x0) = 0, h1(x0) = 0).
    """
    import sympy as sp

    n = len(symbols)
    expr = sp.sympify(expr)
    shift = {s: s + float(c) for s, c in zip(symbols, x0) if c != 0}
    if shift:
        expr = expr.xreplace(shift)
    if highest < 0:
        return Polynomial.zero(n)
    if expr.is_polynomial(*symbols):
        poly = _from_sympy(expr, symbols, name)
    else:
        t = sp.Dummy("t")
        scaled = expr.xreplace({s: t * s for s in symbols})
        try:
            series = sp.series(scaled, t, 0, highest + 1).removeO()
        except (ValueError, NotImplementedError, sp.PoleError) as exc:
            raise SynthesisError(f"{name}: not analytic at the operating point: {exc}") from exc
        poly = _from_sympy(sp.expand(series.subs(t, 1)), symbols, name)
    poly = poly.truncate(highest)
    low = [d for d in range(lowest) if len(poly.homogeneous(d))]
    if low and np.max(np.abs(poly.truncate(lowest - 1).coefs)) > 1e-12 * max(
        1.0, float(np.max(np.abs(poly.coefs)))
    ):
        raise SynthesisError(
            f"{name} = {float(poly.truncate(lowest - 1).coefs[0]):.6g} at the operating "
            "point: expected 0 (the operating point must be an equilibrium with u = w = 0)"
        )
    if low:
        keep = poly.exponents.sum(axis=1) >= lowest
        poly = Polynomial(poly.exponents[keep], poly.coefs[keep])
    return poly


def _from_sympy(expr, symbols, name) -> Polynomial:
    try:
        return Polynomial.from_sympy(expr, symbols)
    except ValueError as exc:
        raise SynthesisError(f"{name}: {exc}") from exc


# ----------------------------------------------------------------------------- Riccati


@dataclass(frozen=True)
class RiccatiSolution:
    """Stabilising solution of the game Riccati equation (28) and its checks."""

    theta: np.ndarray
    residual: float
    game_eigs: np.ndarray


def _riccati_attempt(f_mat, g1m, g2m, q_mat, chi, gamma):
    """Stabilising positive semidefinite X of ``F^T X + X F - X S X + Q = 0`` or the reason
    there is none: ``scipy.linalg.solve_continuous_are`` with the indefinite weight
    ``R = diag(chi, -gamma^2 I)`` on ``B = [G2, G1]`` (so ``B R^-1 B^T = S``)."""
    m1 = g1m.shape[1] if g1m.size else 0
    b = np.hstack([g2m, g1m]) if m1 else g2m
    r = linalg.block_diag(chi, -(gamma**2) * np.eye(m1)) if m1 else chi
    try:
        x = linalg.solve_continuous_are(f_mat, b, q_mat, r)
    except (linalg.LinAlgError, ValueError) as exc:
        return None, str(exc)
    x = 0.5 * (x + x.T)
    s_mat = _s_matrix(g1m, g2m, chi, gamma)
    closed = np.linalg.eigvals(f_mat - s_mat @ x)
    if np.max(closed.real) >= 0:
        return None, f"the solution does not stabilise F - S X (eigenvalues {closed})"
    min_eig = float(np.min(np.linalg.eigvalsh(x)))
    if min_eig < -1e-9 * max(1.0, float(np.max(np.abs(x)))):
        return (
            None,
            f"the stabilising solution is not positive semidefinite (min eig {min_eig:.3g})",
        )
    return x, ""


def _s_matrix(g1m, g2m, chi, gamma):
    s = g2m @ np.linalg.solve(chi, g2m.T)
    if g1m.size:
        s = s - (g1m @ g1m.T) / gamma**2
    return s


def solve_game_riccati(f_mat, g1m, g2m, q_mat, chi, gamma: float) -> RiccatiSolution:
    """Stabilising Theta of eq. (28) (``scipy.linalg.solve_continuous_are``, indefinite R).

    Raises
    ------
    SynthesisError
        No stabilising positive definite solution at this gamma.
    """
    s_mat = _s_matrix(g1m, g2m, chi, gamma)
    theta, why = _riccati_attempt(f_mat, g1m, g2m, q_mat, chi, gamma)
    if theta is None:
        raise SynthesisError(f"gamma = {gamma:g}: game Riccati equation (28) unsolvable: {why}")
    parts = (f_mat.T @ theta, theta @ f_mat, theta @ s_mat @ theta, q_mat)
    residual = parts[0] + parts[1] - parts[2] + parts[3]
    scale = max(float(np.max(np.abs(p))) for p in parts)
    return RiccatiSolution(
        theta=theta,
        residual=float(np.max(np.abs(residual))) / scale,
        game_eigs=np.linalg.eigvals(f_mat - s_mat @ theta),
    )


def _feasible(f_mat, g1m, g2m, q_mat, chi, gamma) -> bool:
    return _riccati_attempt(f_mat, g1m, g2m, q_mat, chi, gamma)[0] is not None


def gamma_min(f_mat, g1m, g2m, q_mat, chi, *, rtol: float = 1e-6) -> float:
    """Smallest gamma with a stabilising Riccati solution (bisection in log gamma).

    Returns 0 when every gamma > 0 is feasible (e.g. no disturbance input).

    Raises
    ------
    SynthesisError
        Not solvable for any gamma up to 1e12 (model not stabilisable or not detectable).
    """
    hi = 1.0
    while not _feasible(f_mat, g1m, g2m, q_mat, chi, hi):
        hi *= 10.0
        if hi > 1e12:
            raise SynthesisError(
                "no stabilising Riccati solution for any gamma up to 1e12: the linearised "
                "model is not stabilisable by u (or the penalty does not detect an unstable mode)"
            )
    if not np.any(g1m):
        return 0.0
    lo = hi
    while _feasible(f_mat, g1m, g2m, q_mat, chi, lo):
        hi = lo
        lo /= 10.0
        if lo < 1e-12 * max(1.0, hi):
            return 0.0
    while hi - lo > rtol * hi:
        mid = math.sqrt(lo * hi)
        if _feasible(f_mat, g1m, g2m, q_mat, chi, mid):
            hi = mid
        else:
            lo = mid
    return hi


def _check_stabilisable(f_mat, g2m) -> None:
    """PBH test of (F, G2) on the eigenvalues with Re >= 0."""
    n = f_mat.shape[0]
    for lam in np.linalg.eigvals(f_mat):
        if lam.real >= -1e-9:
            pbh = np.hstack([f_mat - lam * np.eye(n), g2m.astype(complex)])
            if np.linalg.matrix_rank(pbh, tol=1e-9 * max(1.0, np.linalg.norm(pbh))) < n:
                raise SynthesisError(
                    f"model not stabilisable: the mode at eigenvalue {lam:.4g} of the "
                    "linearised drift F cannot be moved by the control input g2(0)"
                )


# ----------------------------------------------------------------------------- result


@dataclass
class SynthesisResult:
    """Everything a synthesis produced.

    Attributes
    ----------
    theta : numpy.ndarray (n, n)
        Storage function's quadratic term V[2] = x^T Theta x (eq. 28).
    storage : list of Polynomial
        V[2], V[3], ..., V[q+1] (``terms`` is the same list).
    u : list of Polynomial
        Control law per input, degrees 1..q (eq. 17, paper normalisation).
    w : list of Polynomial
        Worst-case disturbance per channel, degrees 1..q (eq. 18).
    linear_gain : numpy.ndarray
        u[1] = linear_gain @ x: shape (n,) for one input, (m, n) otherwise.
    gamma, gamma_min : float
        Attenuation level used and the smallest feasible one.
    order : int
        Taylor order q.
    hji_residual : float
        max |HJI(x)| over :attr:`hji_samples`.
    hji_samples : numpy.ndarray (N, n)
        Sample states (default: 64 points uniform in [-0.1, 0.1]^n, seed 0).
    closed_loop_eigs : numpy.ndarray
        Eigenvalues of F + G2 K_u (the linear closed loop with w = 0).
    game_eigs : numpy.ndarray
        Eigenvalues of A_cl = F + G1 K_w + G2 K_u (the operator of the higher degrees).
    riccati_residual : float
        max |residual of (28)| / the largest entry of its four terms.
    model : PolynomialModel
        The expanded plant (for :meth:`hji`).
    """

    theta: np.ndarray
    storage: list
    u: list
    w: list
    linear_gain: np.ndarray
    gamma: float
    gamma_min: float
    order: int
    hji_residual: float
    hji_samples: np.ndarray
    closed_loop_eigs: np.ndarray
    game_eigs: np.ndarray
    riccati_residual: float
    model: PolynomialModel
    info: dict = field(default_factory=dict)

    @property
    def terms(self) -> list:
        """Storage function terms V[2..q+1]."""
        return self.storage

    @property
    def storage_function(self) -> Polynomial:
        """V = V[2] + ... + V[q+1]."""
        return Polynomial(
            np.vstack([p.exponents for p in self.storage]),
            np.concatenate([p.coefs for p in self.storage]),
        )

    def hji(self, x) -> np.ndarray:
        """HJI left side (19) of the truncated V at states ``x`` (N, n) for the model."""
        return hji_values(self.model, self.storage_function, self.gamma, x)

    def u_term(self, degree: int, channel: int = 0) -> Polynomial:
        """u[degree] (homogeneous part of the control law)."""
        return self.u[channel].homogeneous(degree)

    def w_term(self, degree: int, channel: int = 0) -> Polynomial:
        return self.w[channel].homogeneous(degree)

    def sympy(self):
        """Display form: dict of sympy expressions ``V``, ``u`` (list), ``w`` (list)."""
        import sympy as sp

        syms = sp.symbols(list(self.model.state_names))
        return {
            "V": self.storage_function.to_sympy(syms),
            "u": [p.to_sympy(syms) for p in self.u],
            "w": [p.to_sympy(syms) for p in self.w],
        }

    def to_dict(self) -> dict:
        """JSON-ready form; eigenvalues as [re, im] pairs."""
        return {
            "theta": self.theta.tolist(),
            "storage": [p.to_json() for p in self.storage],
            "u": [p.to_json() for p in self.u],
            "w": [p.to_json() for p in self.w],
            "linear_gain": np.asarray(self.linear_gain).tolist(),
            "gamma": self.gamma,
            "gamma_min": self.gamma_min,
            "order": self.order,
            "hji_residual": self.hji_residual,
            "hji_samples": self.hji_samples.tolist(),
            "closed_loop_eigs": _pairs(self.closed_loop_eigs),
            "game_eigs": _pairs(self.game_eigs),
            "riccati_residual": self.riccati_residual,
            "model": self.model.to_dict(),
            "info": self.info,
        }

    @classmethod
    def from_dict(cls, data: dict) -> SynthesisResult:
        model = PolynomialModel.from_dict(data["model"])
        n = model.n

        def polys(items):
            return [Polynomial.from_json(p, n) for p in items]

        return cls(
            theta=np.array(data["theta"], dtype=float),
            storage=polys(data["storage"]),
            u=polys(data["u"]),
            w=polys(data["w"]),
            linear_gain=np.array(data["linear_gain"], dtype=float),
            gamma=float(data["gamma"]),
            gamma_min=float(data["gamma_min"]),
            order=int(data["order"]),
            hji_residual=float(data["hji_residual"]),
            hji_samples=np.array(data["hji_samples"], dtype=float).reshape(-1, n),
            closed_loop_eigs=_unpairs(data["closed_loop_eigs"]),
            game_eigs=_unpairs(data["game_eigs"]),
            riccati_residual=float(data["riccati_residual"]),
            model=model,
            info=dict(data.get("info", {})),
        )


def _pairs(eigs) -> list:
    return [[float(z.real), float(z.imag)] for z in np.asarray(eigs, dtype=complex)]


def _unpairs(pairs) -> np.ndarray:
    return np.array([complex(re, im) for re, im in pairs])


# ----------------------------------------------------------------------------- HJI


def hji_values(model: PolynomialModel, storage: Polynomial, gamma: float, x) -> np.ndarray:
    """HJI (19) ``V_x f + |h1|^2 - u^T chi u + gamma^2 |w|^2`` at states ``x`` (N, n)."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    grad = gradient_values(storage, x)  # (N, n)
    fx = np.stack([p(x) for p in model.f], axis=-1)
    g1 = np.stack([np.stack([p(x) for p in row], axis=-1) for row in model.g1], axis=-2)
    g2 = np.stack([np.stack([p(x) for p in row], axis=-1) for row in model.g2], axis=-2)
    hx = np.stack([p(x) for p in model.h1], axis=-1)
    u = -0.5 * np.linalg.solve(model.chi, np.einsum("Nij,Ni->Nj", g2, grad).T).T
    w = 0.5 / gamma**2 * np.einsum("Nij,Ni->Nj", g1, grad)
    return (
        np.einsum("Ni,Ni->N", grad, fx)
        + np.einsum("Ni,Ni->N", hx, hx)
        - np.einsum("Ni,ij,Nj->N", u, model.chi, u)
        + gamma**2 * np.einsum("Ni,Ni->N", w, w)
    )


def monomial_values(alg: HomogeneousAlgebra, x: np.ndarray, degree: int) -> list[np.ndarray]:
    """Values (N, size(d)) of every basis monomial of degree d = 0..degree at points x."""
    x = np.atleast_2d(x)
    values = [np.ones((x.shape[0], 1))]
    for d in range(1, degree + 1):
        table = alg.mul_table(d - 1, 1)  # (size(d-1), n): index of x^alpha * x_j
        out = np.empty((x.shape[0], alg.size(d)))
        prev = values[-1]
        for j in range(alg.n):
            out[:, table[:, j]] = prev * x[:, j : j + 1]
        values.append(out)
    return values


def gradient_values(poly: Polynomial, x) -> np.ndarray:
    """Gradient (N, n) of a polynomial at points x (N, n), through the dense basis.

    Cost ~ N * (number of monomials), instead of evaluating n derivative polynomials
    term by term.
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))
    n, top = poly.nvars, max(poly.degree, 1)
    alg = _algebra(n, top)
    mono = monomial_values(alg, x, top - 1)
    out = np.zeros((x.shape[0], n))
    for d in range(1, top + 1):
        c = alg.from_polynomial(poly, d)
        if np.any(c):
            out += mono[d - 1] @ alg.grad(c, d).T
    return out


def default_samples(n: int, count: int = 64, scale: float = 0.1, seed: int = 0) -> np.ndarray:
    """``count`` states uniform in [-scale, scale]^n from a seeded generator."""
    return np.random.default_rng(seed).uniform(-scale, scale, size=(count, n))


# ----------------------------------------------------------------------------- synthesis


@lru_cache(maxsize=8)
def _algebra(n: int, max_degree: int) -> HomogeneousAlgebra:
    """Shared algebra (its product/derivative tables are cached inside)."""
    return HomogeneousAlgebra(n, max_degree)


def _dense(alg, poly: Polynomial, lowest: int, highest: int) -> dict[int, np.ndarray]:
    return {d: alg.from_polynomial(poly, d) for d in range(lowest, highest + 1)}


def synthesize(
    model: PolynomialModel,
    gamma: float,
    order: int | None = None,
    *,
    samples=None,
) -> SynthesisResult:
    """NHSF synthesis of Taylor order ``order`` (default ``model.order``).

    Parameters
    ----------
    model : PolynomialModel
        Expanded at least to ``order``.
    gamma : float
        Attenuation level gamma > 0; must be >= gamma_min.
    order : int, optional
        q >= 1: u and w get degrees 1..q, V degrees 2..q+1.
    samples : array_like (N, n), optional
        States for :attr:`SynthesisResult.hji_residual` (default :func:`default_samples`).

    Raises
    ------
    SynthesisError
        q < 1 or above the model's order, gamma <= 0, gamma < gamma_min (the message
        states gamma_min), a non-stabilisable model, or a failed check.
    """
    order = _check_order(model.order if order is None else order)
    if order > model.order:
        raise SynthesisError(
            f"order q = {order} exceeds the model's Taylor order {model.order}: expand it further"
        )
    if not (isinstance(gamma, (int, float, np.floating)) and math.isfinite(gamma) and gamma > 0):
        raise SynthesisError(f"gamma = {gamma!r}: expected a finite value > 0")
    gamma = float(gamma)
    n, r, m = model.n, model.n_disturbances, model.n_inputs
    chi = np.asarray(model.chi, dtype=float)
    if chi.shape != (m, m) or np.any(np.linalg.eigvalsh(0.5 * (chi + chi.T)) <= 0):
        raise SynthesisError(f"chi = {chi.tolist()}: expected a {m}x{m} positive definite matrix")
    q = order
    alg = _algebra(n, q + 1)

    # dense homogeneous pieces: f[d] (n, N_d), g[l] (n, cols, N_l), h[d] (s, N_d)
    f = {d: np.stack([alg.from_polynomial(p, d) for p in model.f]) for d in range(1, q + 1)}
    h = {d: np.stack([alg.from_polynomial(p, d) for p in model.h1]) for d in range(1, q + 1)}
    g1 = {
        lv: np.stack([np.stack([alg.from_polynomial(p, lv) for p in row]) for row in model.g1])
        for lv in range(0, q)
    }
    g2 = {
        lv: np.stack([np.stack([alg.from_polynomial(p, lv) for p in row]) for row in model.g2])
        for lv in range(0, q)
    }
    f_mat = f[1]  # degree-1 basis is e_0..e_{n-1}: f[1][i, j] = dF_i/dx_j
    g1m, g2m = g1[0][:, :, 0], g2[0][:, :, 0]
    h_mat = h[1]
    q_mat = h_mat.T @ h_mat

    _check_stabilisable(f_mat, g2m)
    g_min = gamma_min(f_mat, g1m, g2m, q_mat, chi)
    if not _feasible(f_mat, g1m, g2m, q_mat, chi, gamma):
        raise SynthesisError(
            f"gamma = {gamma:g} is below gamma_min = {g_min:.6g}: the game Riccati equation "
            f"(28) has no stabilising solution; choose gamma >= {g_min:.6g}"
        )
    ric = solve_game_riccati(f_mat, g1m, g2m, q_mat, chi, gamma)
    theta = ric.theta
    if np.min(np.linalg.eigvalsh(theta)) <= 0:
        raise SynthesisError(
            "Theta is not positive definite (min eigenvalue "
            f"{np.min(np.linalg.eigvalsh(theta)):.3g}): penalise every state (weights > 0)"
        )
    if ric.residual > 1e-8:
        raise SynthesisError(f"Riccati residual {ric.residual:.3g} too large (ill-conditioned)")
    if np.max(ric.game_eigs.real) >= 0:
        raise SynthesisError("closed loop under the worst-case disturbance is not Hurwitz")

    # storage V[2] = x^T Theta x in the degree-2 basis
    e2 = alg.exponents(2)
    i2 = np.array([np.flatnonzero(row)[0] for row in e2])
    j2 = np.array([np.flatnonzero(row)[-1] for row in e2])
    v = {2: np.where(i2 == j2, 1.0, 2.0) * theta[i2, j2]}
    grad = {2: alg.grad(v[2], 2)}  # (n, n): grad[2][i, j] = 2 (Theta x)_i coefficient of x_j
    chi_inv = np.linalg.inv(chi)
    # u[d], w[d]: (m, N_d), (r, N_d)
    u = {1: -0.5 * chi_inv @ (g2m.T @ grad[2])}
    w = {1: 0.5 / gamma**2 * (g1m.T @ grad[2])}
    k_u, k_w = u[1], w[1]  # (m, n), (r, n)
    a_cl = f_mat + g2m @ k_u + g1m @ k_w
    closed_loop = np.linalg.eigvals(f_mat + g2m @ k_u)
    if np.max(closed_loop.real) >= 0:
        raise SynthesisError("linear closed loop F + G2 K is not Hurwitz")

    # |h1|^2 by degree
    hh = {}
    for d in range(3, q + 2):
        acc = np.zeros(alg.size(d))
        for a in range(1, d):
            b = d - a
            if a <= q and b <= q and a <= b:
                term = sum(alg.mul(h[a][s], a, h[b][s], b) for s in range(h[a].shape[0]))
                acc = acc + (term if a == b else 2.0 * term)
        hh[d] = acc

    schur = linalg.schur(a_cl.astype(complex), output="complex") if q >= 2 else None
    f_nonzero = {d: [i for i in range(n) if np.any(f[d][i])] for d in f}
    g2_nz = {lv: np.any(g2[lv]) for lv in g2}
    g1_nz = {lv: np.any(g1[lv]) for lv in g1}
    chi_u1 = chi @ u[1]
    solve_residual = 0.0

    def input_term(gmat, gnz, k):
        """sum_{l=1}^{k-1} g_l^T grad V[k+1-l]: (cols, N_k), without the V[k+1] part."""
        cols = gmat[0].shape[1]
        out = np.zeros((cols, alg.size(k)))
        for lv in range(1, k):
            if not gnz[lv]:
                continue
            gv = grad[k + 1 - lv]
            for c in range(cols):
                for j in range(n):
                    if np.any(gmat[lv][j, c]):
                        out[c] += alg.mul(gmat[lv][j, c], lv, gv[j], k - lv)
        return out

    def quad(weight_vec_a, a, vec_b, b):
        return sum(alg.mul(weight_vec_a[i], a, vec_b[i], b) for i in range(vec_b.shape[0]))

    for k in range(2, q + 1):
        deg = k + 1
        rhs = hh[deg].copy()
        for d in range(2, k + 1):  # grad V[j] . f[d], j = k + 2 - d
            j = k + 2 - d
            for i in f_nonzero[d]:
                rhs += alg.mul(grad[j][i], j - 1, f[d][i], d)
        u_tilde = -0.5 * chi_inv @ input_term(g2, g2_nz, k)
        w_tilde = 0.5 / gamma**2 * input_term(g1, g1_nz, k)
        for a in range(2, k):  # pairs a + b = k + 1 with 2 <= a <= b <= k - 1
            b = deg - a
            if b < a or b > k - 1:
                continue
            factor = 1.0 if a == b else 2.0
            rhs -= factor * quad(chi @ u[a], a, u[b], b)
            rhs += factor * gamma**2 * quad(w[a], a, w[b], b)
        rhs -= 2.0 * quad(chi_u1, 1, u_tilde, k)
        rhs += 2.0 * gamma**2 * quad(w[1], 1, w_tilde, k)
        coeffs = solve_linear_vector_field(alg, -rhs, deg, a_cl, method="schur", schur=schur)
        check = apply_linear_vector_field(alg, coeffs, deg, a_cl) + rhs
        rel = float(np.max(np.abs(check))) / max(1e-300, float(np.max(np.abs(rhs))))
        if rel > 1e-10:  # one step of iterative refinement
            coeffs = coeffs + solve_linear_vector_field(
                alg, -check, deg, a_cl, method="schur", schur=schur
            )
            check = apply_linear_vector_field(alg, coeffs, deg, a_cl) + rhs
            rel = float(np.max(np.abs(check))) / max(1e-300, float(np.max(np.abs(rhs))))
        solve_residual = max(solve_residual, rel if np.any(rhs) else 0.0)
        v[deg] = coeffs
        grad[deg] = alg.grad(coeffs, deg)
        u[k] = u_tilde - 0.5 * chi_inv @ (g2m.T @ grad[deg])
        w[k] = w_tilde + 0.5 / gamma**2 * (g1m.T @ grad[deg])

    storage = [alg.to_polynomial({d: v[d]}) for d in range(2, q + 2)]
    u_polys = [alg.to_polynomial({d: u[d][i] for d in range(1, q + 1)}) for i in range(m)]
    w_polys = [alg.to_polynomial({d: w[d][i] for d in range(1, q + 1)}) for i in range(r)]
    samples = default_samples(n) if samples is None else np.atleast_2d(samples)
    total = alg.to_polynomial({d: v[d] for d in v})
    residual = float(np.max(np.abs(hji_values(model, total, gamma, samples))))
    return SynthesisResult(
        theta=theta,
        storage=storage,
        u=u_polys,
        w=w_polys,
        linear_gain=k_u[0].copy() if m == 1 else k_u.copy(),
        gamma=gamma,
        gamma_min=g_min,
        order=q,
        hji_residual=residual,
        hji_samples=np.asarray(samples, dtype=float),
        closed_loop_eigs=closed_loop,
        game_eigs=ric.game_eigs,
        riccati_residual=ric.residual,
        model=model,
        info={"operator_solve_residual": solve_residual},
    )
