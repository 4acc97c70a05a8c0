"""Thin adapter around PyYAML: one safe, strict loader for every safeplan YAML file.

PyYAML's ``safe_load`` is YAML 1.1 with three traps for data files, closed here once
for every format (docs/formats.md, "Numbers and limits"):

- Numbers: YAML 1.1 needs a dot for scientific notation, so ``1e-3`` is the *string*
  ``'1e-3'``, while ``010`` is octal 8, ``0x1F`` is 31 and ``1:30`` is 90. Here a
  plain scalar is a number exactly when it is written as a decimal number: an
  integer without leading zeros (``0``, ``-12``), a decimal with a dot (``0.5``,
  ``.5``, ``1.``) or scientific notation with or without a dot (``1e-3``,
  ``2.5E+4``), plus ``.inf`` / ``.nan`` (which number fields then refuse). Octal,
  hexadecimal, binary, sexagesimal and underscore forms stay strings, which number
  fields refuse with the field named.
- Duplicate mapping keys: refused with the key and its line (PyYAML keeps the last).
- Resources: documents nested deeper than ``TOL.max_nesting`` levels are refused
  while they are parsed (before any recursion could overflow the stack), and so are
  documents with more than ``TOL.max_document_nodes`` values once aliases are
  expanded (a "billion laughs" bomb is refused after composing a few nodes) and
  recursive aliases.
"""

from __future__ import annotations

import re

import yaml
from yaml.composer import Composer
from yaml.constructor import ConstructorError, SafeConstructor
from yaml.events import AliasEvent
from yaml.nodes import MappingNode, ScalarNode, SequenceNode
from yaml.parser import Parser
from yaml.reader import Reader
from yaml.resolver import Resolver
from yaml.scanner import Scanner

from safeplan.io.values import short_repr
from safeplan.tolerances import TOL

__all__ = ["DocumentError", "YAMLError", "load_yaml"]

#: PyYAML's base error (malformed YAML), re-exported so callers need not import yaml
YAMLError = yaml.YAMLError

_INT_TAG = "tag:yaml.org,2002:int"
_FLOAT_TAG = "tag:yaml.org,2002:float"
_MERGE_TAG = "tag:yaml.org,2002:merge"

_INT = re.compile(r"^[-+]?(?:0|[1-9][0-9]*)$")
_FLOAT = re.compile(
    r"""^(?:[-+]?(?:[0-9]+\.[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?
        |[-+]?[0-9]+[eE][-+]?[0-9]+
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
    re.X,
)


class DocumentError(Exception):
    """A YAML document safeplan refuses: duplicate key, too deep, too large.

    Attributes:
        message: what is wrong.
        line: 1-based line of the offending place (None if unknown).
        column: 1-based column (None if unknown).
        detail: more to say after the place (may be empty).
    """

    def __init__(self, message: str, mark=None, detail: str = "") -> None:
        self.message = message
        self.line = None if mark is None else mark.line + 1
        self.column = None if mark is None else mark.column + 1
        self.detail = detail
        at = "" if mark is None else f" at line {self.line}, column {self.column}"
        super().__init__(f"{message}{at}{detail}")


def _too_deep(mark, how: str = "") -> DocumentError:
    return DocumentError(f"nested deeper than {TOL.max_nesting} levels{how}", mark)


class _Resolver(Resolver):
    """YAML 1.1 tag resolution with safeplan's number rule (module docstring)."""


_Resolver.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag not in (_INT_TAG, _FLOAT_TAG)]
    for first, resolvers in Resolver.yaml_implicit_resolvers.items()
}
_Resolver.add_implicit_resolver(_INT_TAG, _INT, list("-+0123456789"))
_Resolver.add_implicit_resolver(_FLOAT_TAG, _FLOAT, list("-+0123456789."))


class _LimitedScanner(Scanner):
    """Scanner that stops at the first flow or block level past ``TOL.max_nesting``.

    The composer checks the depth too; stopping here as well keeps PyYAML from
    scanning far ahead (it looks up to 1024 characters ahead for a possible key).
    """

    def fetch_flow_collection_start(self, TokenClass) -> None:
        if self.flow_level >= TOL.max_nesting:
            raise _too_deep(self.get_mark())
        super().fetch_flow_collection_start(TokenClass)

    def add_indent(self, column) -> bool:
        if self.indent < column and len(self.indents) >= TOL.max_nesting:
            raise _too_deep(self.get_mark())
        return super().add_indent(column)


class _LimitedComposer(Composer):
    """Composer that bounds nesting depth and the alias-expanded size while composing.

    ``_measure`` holds, for every composed collection node, its size and height with
    aliases expanded: an alias then costs what its anchor expands to, so an
    exponential alias bomb is refused after its first few levels.
    """

    def __init__(self) -> None:
        super().__init__()
        self._depth = 0
        self._nodes = 0
        self._measure: dict[int, tuple[int, int]] = {}

    def _measure_of(self, node) -> tuple[int, int]:
        if isinstance(node, ScalarNode):
            return 1, 1
        return self._measure[id(node)]

    def _add_nodes(self, count: int, mark, how: str = "") -> None:
        self._nodes += count
        if self._nodes > TOL.max_document_nodes:
            raise DocumentError(f"more than {TOL.max_document_nodes} values{how}", mark)

    def compose_node(self, parent, index):
        if self.check_event(AliasEvent):
            event = self.peek_event()
            target = self.anchors.get(event.anchor)
            if target is not None:  # an undefined alias is PyYAML's own error
                if not isinstance(target, ScalarNode) and id(target) not in self._measure:
                    raise DocumentError(
                        f"recursive alias *{event.anchor} (it refers to a value that contains it)",
                        event.start_mark,
                    )
                size, height = self._measure_of(target)
                self._add_nodes(size, event.start_mark, " (aliases expanded)")
                if self._depth + height > TOL.max_nesting:
                    raise _too_deep(event.start_mark, " (aliases expanded)")
            return super().compose_node(parent, index)
        mark = self.peek_event().start_mark
        self._depth += 1
        try:
            if self._depth > TOL.max_nesting:
                raise _too_deep(mark)
            self._add_nodes(1, mark)
            node = super().compose_node(parent, index)
        finally:
            self._depth -= 1
        if isinstance(node, SequenceNode):
            children = node.value
        elif isinstance(node, MappingNode):
            children = [n for pair in node.value for n in pair]
        else:
            return node
        measures = [self._measure_of(c) for c in children]
        self._measure[id(node)] = (
            1 + sum(m[0] for m in measures),
            1 + max((m[1] for m in measures), default=0),
        )
        return node


class _StrictConstructor(SafeConstructor):
    """SafeConstructor that refuses duplicate mapping keys."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, MappingNode):
            first_at: dict = {}
            for key_node, _ in node.value:
                if not isinstance(key_node, ScalarNode) or key_node.tag == _MERGE_TAG:
                    continue  # merges may override; complex keys: PyYAML's own checks
                key = self.construct_object(key_node, deep=deep)
                try:
                    earlier = first_at.get(key)
                except TypeError:
                    continue
                if earlier is not None:
                    raise DocumentError(
                        f"duplicate key {short_repr(key)}",
                        key_node.start_mark,
                        f" (first given at line {earlier.line + 1})",
                    )
                first_at[key] = key_node.start_mark
        return super().construct_mapping(node, deep=deep)


def _checked(construct):
    """A PyYAML scalar constructor whose failures on odd input become YAML errors.

    PyYAML's own ones raise IndexError on an empty ``!!int``, KeyError on an empty
    ``!!bool``, AttributeError on a bad ``!!timestamp`` and ValueError on an integer of
    more than 4300 digits.
    """

    def construct_checked(self, node):
        try:
            return construct(self, node)
        except (ValueError, IndexError, KeyError, AttributeError, TypeError) as exc:
            raise ConstructorError(
                None, None, f"cannot read {node.value[:40]!r} as {node.tag}: {exc}", node.start_mark
            ) from exc

    return construct_checked


for _tag in ("bool", "int", "float", "timestamp", "binary"):
    _StrictConstructor.add_constructor(
        f"tag:yaml.org,2002:{_tag}",
        _checked(SafeConstructor.yaml_constructors[f"tag:yaml.org,2002:{_tag}"]),
    )


class _Loader(Reader, _LimitedScanner, Parser, _LimitedComposer, _StrictConstructor, _Resolver):
    """PyYAML's pure-Python safe loader with safeplan's numbers, keys and limits."""

    def __init__(self, stream) -> None:
        Reader.__init__(self, stream)
        _LimitedScanner.__init__(self)
        Parser.__init__(self)
        _LimitedComposer.__init__(self)
        _StrictConstructor.__init__(self)
        _Resolver.__init__(self)


def load_yaml(text: str) -> object:
    """Parse one YAML document with safeplan's rules (module docstring).

    Raises:
        DocumentError: duplicate key, too deep, too many values, recursive alias.
        yaml.YAMLError: malformed YAML (PyYAML's message and position).
        ValueError: an integer literal too long for Python to convert.
    """
    loader = _Loader(text)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()
