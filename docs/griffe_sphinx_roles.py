"""A griffe extension for the API reference: the docstrings' Sphinx roles as code.

The modules' numpydoc docstrings name other objects with Sphinx roles
(``:class:`~auvsim.runs.core.SteppingCore```), which Markdown would print as they are. This
turns each into inline code (``~`` keeps the last component, as Sphinx shows it) and a
paragraph's closing ``::`` into ``:``; the docstrings themselves stay as they are.
"""

from __future__ import annotations

import re

import griffe

ROLE = re.compile(r":(?:py:)?(?:class|func|meth|mod|data|attr|exc|obj|const):`(~?)([^`]+)`")
LITERAL_MARK = re.compile(r"(\S)::$", re.MULTILINE)


def _role_as_code(found: re.Match) -> str:
    target = found[2]
    return f"`{target.rsplit('.', 1)[-1] if found[1] else target}`"


def markdown_of(docstring: str) -> str:
    """``docstring`` with its Sphinx roles as inline code and ``::`` marks as ``:``."""
    return LITERAL_MARK.sub(r"\1:", ROLE.sub(_role_as_code, docstring))


class SphinxRoles(griffe.Extension):
    """Rewrites every loaded object's docstring with :func:`markdown_of`."""

    def on_instance(self, *, obj: griffe.Object, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = markdown_of(obj.docstring.value)
