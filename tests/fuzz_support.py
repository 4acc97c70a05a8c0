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
