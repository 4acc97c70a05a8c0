"""Hypothesis strategies shared by the loader fuzz tests: junk values and document mutation."""

from __future__ import annotations

import math

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

FUZZ = settings(
    max_examples=200,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)


def junk_strategies(field_names, max_leaves: int = 16):
    """``(junk, junk_keys)``: nested junk documents and keys biased towards real field names."""
    scalars = st.one_of(
        st.none(),
        st.booleans(),
        st.integers(min_value=-(2**70), max_value=2**70),
        st.sampled_from([0, 1, -1, 10**400, -(10**400)]),
        st.floats(allow_nan=True, allow_infinity=True),
        st.sampled_from([0.0, -0.0, 1e-300, 1e300, math.nan, math.inf, -math.inf]),
        st.text(max_size=6),
        st.sampled_from(list(field_names)),
    )
    keys = st.one_of(st.sampled_from(list(field_names)), st.text(max_size=4), st.integers(-3, 3))
    junk = st.recursive(
        scalars,
        lambda children: st.one_of(
            st.lists(children, max_size=4), st.dictionaries(keys, children, max_size=5)
        ),
        max_leaves=max_leaves,
    )
    return junk, keys


def _paths(node, prefix=()):
    """Every key path inside a nested dict/list document."""
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for key, value in items:
        yield (*prefix, key)
        if isinstance(value, (dict, list)):
            yield from _paths(value, (*prefix, key))


def mutate(draw, doc, junk, junk_keys):
    """Replace, delete or add one to three values anywhere inside ``doc`` (in place)."""
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(doc))
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = doc
        for key in path[:-1]:
            parent = parent[key]
        action = draw(st.sampled_from(["replace", "replace", "delete", "add"]))
        if action == "replace":
            parent[path[-1]] = draw(junk)
        elif action == "delete":
            del parent[path[-1]]
        elif isinstance(parent, dict):
            parent[draw(junk_keys)] = draw(junk)
        else:
            parent.append(draw(junk))
    return doc


# ---------------------------------------------------------------- whole-file fuzzing
#: numbers that break naive code: zeros, signs, tiny, huge, beyond a float, non-finite
NASTY_NUMBERS = (
    0, -1, 1, 2**53 + 1, 2**64, 10**400, -(10**400),
    0.0, -0.0, 1e-300, -1e-300, 5e-324, 1e-13, 1e-7, 1e5, 1e155, 1e308, -1e308,
    math.nan, math.inf, -math.inf,
)  # fmt: skip
#: strings that look like something else: numbers, constants, paths, control characters
NASTY_STRINGS = (
    "", " ", "NaN", "nan", "Infinity", "-Infinity", ".inf", ".nan", "1e3", "0.1", "0x1F",
    "010", "1:30", "1_000", "true", "yes", "null", "~", "\x00", "\t", "\ufeff", "é", "\u202e",
    "..", "/", "/dev/zero", "/proc/self/mem", "package://x/y.stl", "file:///etc/hostname",
    "a" * 300,
)  # fmt: skip
#: factors a number or a list of numbers (a quaternion, a size) is multiplied by
SCALES = (0.0, -1.0, 1e-12, 1e-3, 0.999, 1.001, 1e3, 1e12, 1e300, math.nan, math.inf)


def _leaf_paths(node, prefix=()):
    """Key paths of every scalar and every list of numbers inside a document."""
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for key, value in items:
        path = (*prefix, key)
        if isinstance(value, (dict, list)):
            if isinstance(value, list) and value and all(_is_num(v) for v in value):
                yield path
            yield from _leaf_paths(value, path)
        else:
            yield path


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _scaled(value, factor):
    if _is_num(value):
        try:
            return value * factor
        except OverflowError:
            return math.inf
    if isinstance(value, list):
        return [_scaled(v, factor) for v in value]
    return value


def _retyped(draw, value):
    """The same value in another type: a number as text, a scalar in a list, a list as a map."""
    if isinstance(value, list):
        return draw(
            st.sampled_from([{str(i): v for i, v in enumerate(value)}, value[:1], value * 2, []])
        )
    if isinstance(value, dict):
        return draw(st.sampled_from([list(value.values()), list(value), {}, [value]]))
    return draw(st.sampled_from([str(value), [value], {"value": value}, None, value is None]))


_DOC_ACTIONS = (
    "replace",
    "delete",
    "add",
    "retype",
    "scale",
    "scale",
    "nasty",
    "nasty",
    "nest",
    "list",
    "swap",
)
_BYTE_ACTIONS = (
    "truncate",
    "truncate",
    "flip",
    "insert",
    "bom",
    "tabs",
    "dup_line",
    "drop_line",
    "alias",
    "crlf",
    "nul",
)
_BYTE_BITS = (
    b"{",
    b"}",
    b"[",
    b"]",
    b":",
    b",",
    b'"',
    b"'",
    b"\n- ",
    b": ",
    b"&a ",
    b"*a",
    b"!!binary ",
    b"!!python/object:os.system ",
    b"<<: ",
    b"? ",
    b"\\",
    b"NaN",
    b"1e999",
    b"-",
    b"\xff\xfe",
    b"#",
    b"\n---\n",
    b"%TAG ! x\n",
)
_ALIAS_PREFIXES = (
    b"x: &a [1, 2]\ny: *a\n",
    b"x: *nope\n",
    b"x: &a [*a]\n",
    b"&a [*a]\n",
    b"x: &a\n  <<: *a\n",
)


def mutate_hard(draw, doc, junk, junk_keys, max_changes: int = 3):
    """Break ``doc`` (in place) one to ``max_changes`` times, in ways that reach deep code.

    Besides :func:`mutate`'s replace / delete / add: change a value's type, scale a
    number or a list of numbers (sizes to zero or negative, quaternions off unit length,
    huge values), put in a nasty number or string, nest a value deeper than the loaders
    accept, empty or double a list, swap two values.
    """
    # mostly one change: a document broken once reaches further into the code
    for _ in range(draw(st.sampled_from([1, 1, 1, 2, max_changes]))):
        paths = list(_paths(doc))
        if not paths:
            break
        action = draw(st.sampled_from(_DOC_ACTIONS))
        if action in ("scale", "nasty"):
            paths = list(_leaf_paths(doc)) or paths
        path = draw(st.sampled_from(paths))
        parent = doc
        for key in path[:-1]:
            parent = parent[key]
        key = path[-1]
        value = parent[key]
        if action == "replace":
            parent[key] = draw(junk)
        elif action == "delete":
            del parent[key]
        elif action == "add":
            if isinstance(parent, dict):
                parent[draw(junk_keys)] = draw(junk)
            else:
                parent.insert(draw(st.integers(0, len(parent))), draw(junk))
        elif action == "retype":
            parent[key] = _retyped(draw, value)
        elif action == "scale":
            parent[key] = _scaled(value, draw(st.sampled_from(SCALES)))
        elif action == "nasty":
            parent[key] = draw(st.sampled_from(NASTY_NUMBERS + NASTY_STRINGS))
        elif action == "nest":
            for _ in range(draw(st.sampled_from([1, 2, 50, 99, 150]))):
                value = [value]
            parent[key] = value
        elif action == "list":
            if isinstance(value, list):
                parent[key] = draw(
                    st.sampled_from([[], value[:-1], value + value[-1:], value * 50])
                )
            else:
                parent[key] = [value] * draw(st.sampled_from([0, 2, 3, 4, 7]))
        else:  # swap with a sibling
            siblings = list(parent) if isinstance(parent, dict) else list(range(len(parent)))
            other = draw(st.sampled_from(siblings))
            parent[key], parent[other] = parent[other], value
    return doc


def mutate_bytes(draw, data: bytes) -> bytes:
    """Break the raw text of a file: truncate, flip bytes, a BOM, tabs, a line twice, aliases."""
    for _ in range(draw(st.integers(1, 2))):
        n = len(data)
        at = draw(st.integers(0, n))
        action = draw(st.sampled_from(_BYTE_ACTIONS))
        if action == "truncate":
            data = data[:at]
        elif action == "flip" and n:
            i = min(at, n - 1)
            data = data[:i] + bytes([data[i] ^ draw(st.integers(1, 255))]) + data[i + 1 :]
        elif action == "insert":
            bit = draw(st.binary(max_size=8) | st.sampled_from(_BYTE_BITS))
            data = data[:at] + bit + data[at:]
        elif action == "bom":
            data = draw(st.sampled_from([b"\xef\xbb\xbf", b"\xff\xfe", b"\xfe\xff"])) + data
        elif action == "tabs":
            data = data.replace(b"  ", b"\t")
        elif action in ("dup_line", "drop_line"):
            lines = data.split(b"\n")
            i = draw(st.integers(0, len(lines) - 1))
            if action == "dup_line":
                lines.insert(i, lines[i])
            else:
                del lines[i]
            data = b"\n".join(lines)
        elif action == "alias":
            data = draw(st.sampled_from(_ALIAS_PREFIXES)) + data
        elif action == "crlf":
            data = data.replace(b"\n", b"\r\n")
        else:
            data = data[:at] + b"\x00" + data[at:]
    return data
