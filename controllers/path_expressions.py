"""User path expressions: the text of ``x(s)``, ``y(s)``, ``z(s)`` parsed into sympy without eval.

The grammar is the arithmetic subset of :func:`sympy.sympify`: numbers, the path parameter
``s`` (:data:`S`), the constants ``pi`` and ``E``, ``+ - * / **`` (``^`` meaning power, as in
sympify) and a whitelist of functions. The text is parsed with :mod:`ast` and converted node
by node, so no ``eval`` is ever run on user text. :class:`controllers.paths.ExpressionPath`
differentiates and lambdifies what :func:`parse_path_expression` returns. Nothing here
imports :mod:`auvsim`.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable

import sympy

__all__ = ["S", "PathError", "parse_path_expression"]


class PathError(ValueError):
    """A path definition is invalid: unparsable, uses a foreign symbol, degenerate, ...

    The message starts with the field at fault (``"path.x: ..."``). Raised by the parser
    here and by every path of :mod:`controllers.paths` (which exports it too).
    """


#: The path parameter ``s`` of every expression.
S = sympy.Symbol("s", real=True)

_FUNCTIONS: dict[str, tuple[Callable, int]] = {
    "sin": (sympy.sin, 1),
    "cos": (sympy.cos, 1),
    "tan": (sympy.tan, 1),
    "asin": (sympy.asin, 1),
    "acos": (sympy.acos, 1),
    "atan": (sympy.atan, 1),
    "atan2": (sympy.atan2, 2),
    "sinh": (sympy.sinh, 1),
    "cosh": (sympy.cosh, 1),
    "tanh": (sympy.tanh, 1),
    "exp": (sympy.exp, 1),
    "log": (sympy.log, 1),
    "sqrt": (sympy.sqrt, 1),
    "abs": (sympy.Abs, 1),
    "Abs": (sympy.Abs, 1),
}
_CONSTANTS = {"pi": sympy.pi, "E": sympy.E}
_MAX_EXPRESSION_CHARS = 2000
_MAX_CONSTANT_EXPONENT = 100


def _to_sympy(node: ast.AST, field: str, text: str):
    """Convert a validated AST node into a sympy expression (no eval anywhere)."""
    rec = lambda n: _to_sympy(n, field, text)  # noqa: E731
    if isinstance(node, ast.Expression):
        return rec(node.body)
    if isinstance(node, ast.Constant):
        v = node.value
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise PathError(f"{field}: constant {v!r} in {text!r} is not a real number")
        return sympy.Integer(v) if isinstance(v, int) else sympy.Float(v)
    if isinstance(node, ast.Name):
        if node.id == "s":
            return S
        if node.id in _CONSTANTS:
            return _CONSTANTS[node.id]
        raise PathError(
            f"{field}: unknown symbol {node.id!r} in {text!r}; only the path parameter 's', "
            f"the constants {sorted(_CONSTANTS)} and the functions {sorted(_FUNCTIONS)} "
            "are allowed"
        )
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
        operand = rec(node.operand)
        return -operand if isinstance(node.op, ast.USub) else operand
    if isinstance(node, ast.BinOp) and isinstance(
        node.op, ast.Add | ast.Sub | ast.Mult | ast.Div | ast.Pow
    ):
        left, right = rec(node.left), rec(node.right)
        if isinstance(node.op, ast.Add):
            return left + right
        if isinstance(node.op, ast.Sub):
            return left - right
        if isinstance(node.op, ast.Mult):
            return left * right
        if isinstance(node.op, ast.Div):
            return left / right
        # guard against 9**9**9-style blow-ups: a constant exponent must be small
        if right.is_number and (not right.is_real or abs(float(right)) > _MAX_CONSTANT_EXPONENT):
            raise PathError(
                f"{field}: exponent {right} in {text!r} is out of range "
                f"(|exponent| <= {_MAX_CONSTANT_EXPONENT} for a constant exponent)"
            )
        return left**right
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name):
            raise PathError(
                f"{field}: unsupported syntax {type(node.func).__name__} call in {text!r}; "
                f"only the functions {sorted(_FUNCTIONS)} may be called, by name"
            )
        name = node.func.id
        if name not in _FUNCTIONS:
            raise PathError(
                f"{field}: unknown function {name!r} in {text!r}; allowed: {sorted(_FUNCTIONS)}"
            )
        func, nargs = _FUNCTIONS[name]
        if node.keywords or len(node.args) != nargs:
            raise PathError(f"{field}: {name}() takes {nargs} argument(s) in {text!r}")
        return func(*(rec(a) for a in node.args))
    raise PathError(
        f"{field}: unsupported syntax {type(node).__name__} in {text!r}; use numbers, s, "
        "+ - * / ** (or ^), parentheses and the allowed functions"
    )


def parse_path_expression(text, field: str = "path.x") -> sympy.Expr:
    """Parse a user expression in the path parameter ``s`` into a sympy expression.

    The grammar is the arithmetic subset of :func:`sympy.sympify` (numbers, ``s``, ``pi``,
    ``E``, ``+ - * / **``, ``^`` meaning power as in sympify, and the functions in
    ``_FUNCTIONS``). The string is parsed with :mod:`ast` and converted node by node, so no
    ``eval`` is ever run on user text (``sympify`` itself evaluates its input).

    Parameters
    ----------
    text : str or number
        E.g. ``"100*cos(0.01*s)"``. A plain number is accepted (constant coordinate).
    field : str
        Name used in error messages, e.g. ``"scenario.path.y"``.

    Raises
    ------
    PathError
        The text does not parse, uses a name other than ``s``/``pi``/``E``/an allowed
        function, or has an out-of-range constant exponent.
    """
    if isinstance(text, bool):
        raise PathError(f"{field}: expected an expression string, got {text!r}")
    if isinstance(text, int | float):
        if not math.isfinite(text):
            raise PathError(f"{field}: constant {text!r} is not finite")
        return sympy.Float(text) if isinstance(text, float) else sympy.Integer(text)
    if not isinstance(text, str):
        raise PathError(f"{field}: expected an expression string, got {type(text).__name__}")
    if not text.strip():
        raise PathError(f"{field}: empty expression")
    if len(text) > _MAX_EXPRESSION_CHARS:
        raise PathError(f"{field}: expression longer than {_MAX_EXPRESSION_CHARS} characters")
    source = text.strip().replace("^", "**")
    try:
        tree = ast.parse(source, mode="eval")
    except SyntaxError as exc:
        raise PathError(f"{field}: cannot parse {text!r}: {exc.msg}") from None
    try:
        expr = _to_sympy(tree, field, text)
    except (TypeError, ValueError, ZeroDivisionError, OverflowError) as exc:
        if isinstance(exc, PathError):
            raise
        raise PathError(f"{field}: cannot build {text!r}: {exc}") from None
    extra = expr.free_symbols - {S}
    if extra:
        raise PathError(f"{field}: symbols {sorted(map(str, extra))} other than s in {text!r}")
    if expr.has(sympy.zoo, sympy.nan, sympy.oo, -sympy.oo) or (expr.is_number and not expr.is_real):
        raise PathError(f"{field}: {text!r} is not a finite real expression")
    return expr
