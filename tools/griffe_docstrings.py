"""Griffe extension for the API reference (mkdocs.yml): the docstrings' Sphinx-style markup
read as mkdocstrings reads Markdown.

- ``:class:`~navkit.contract.Command```, ``:func:`name```, ``:mod:``, ``:meth:``, ``:data:``,
  ``:attr:``, ``:exc:``, ``:obj:``: a link to the object's entry in the reference (a name
  without dots is looked up from the docstring's scope, as Sphinx does), or its name in code
  where it has none (an object outside navkit); ``~`` shows the last part only.
- A unit in brackets after a bracketed value (``speeds in [lo, hi] [m/s]``) stays text:
  Markdown reads ``[a] [b]`` (one space or line break between) as a reference link to ``b``,
  which would stop the strict build. ``[text][identifier]`` (no space), the cross-reference
  syntax, is left alone.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:py:)?(?:class|func|meth|data|attr|mod|exc|obj):`(?P<target>[^`]+)`")
#: a code span (kept as it is), or ``]`` + one whitespace + ``[``
_CODE_OR_PAIR = re.compile(r"(`+).*?\1|\](\s)\[", re.S)


def escape_unit_brackets(text: str) -> str:
    """``text`` with the ``[`` of every ``] [`` outside code spans escaped as ``\\[``."""
    return _CODE_OR_PAIR.sub(lambda m: m[0] if m[1] else f"]{m[2]}\\[", text)


def cross_references(text: str, scope: griffe.Object) -> str:
    """``text`` with each Sphinx role made an optional autorefs link (no warning when the
    target has no entry), named from ``scope`` (the documented object) when relative."""

    def link(m: re.Match[str]) -> str:
        written = m["target"].strip()
        name = written.lstrip("~.")
        head, dot, rest = name.partition(".")  # Class.method: the class from the scope
        try:
            target = scope.resolve(head) + dot + rest
        except (griffe.NameResolutionError, griffe.AliasResolutionError, KeyError):
            target = name
        title = name.rpartition(".")[2] if written.startswith("~") else name
        return f'<autoref identifier="{target}" optional><code>{title}</code></autoref>'

    return _ROLE.sub(link, text)


class DocstringMarkup(griffe.Extension):
    """Rewrites every docstring of the loaded package (see the module's docstring)."""

    def on_object(self, *, obj: griffe.Object, loader: griffe.GriffeLoader,
                  **kwargs: Any) -> None:
        if obj.is_alias or obj.docstring is None:
            return
        obj.docstring.value = escape_unit_brackets(cross_references(obj.docstring.value, obj))
