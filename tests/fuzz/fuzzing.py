"""Strategies shared by the fuzz tests: JSON values, mutations of a valid dict (missing, extra and
mistyped keys), byte damage (random bytes, truncation, flipped bytes)."""

from __future__ import annotations

import copy
import os

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

__all__ = ["FUZZ", "json_values", "mutated", "damaged_bytes"]

_PROFILES = {
    "fast": dict(max_examples=12, derandomize=True),
    "thorough": dict(max_examples=400, derandomize=False),
}

#: The settings every fuzz test uses (apply as ``@FUZZ``).
FUZZ = settings(deadline=None, database=None, print_blob=True, report_multiple_bugs=False,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                       HealthCheck.data_too_large],
                **_PROFILES[os.environ.get("EQHAND_FUZZ", "fast")])

_leaf = st.one_of(st.none(), st.booleans(), st.integers(-2**40, 2**40), st.floats(allow_nan=True),
                  st.text(max_size=12))
json_values = st.recursive(_leaf, lambda kids: st.one_of(st.lists(kids, max_size=4),
                                                         st.dictionaries(st.text(max_size=8), kids, max_size=4)),
                           max_leaves=12)


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj[:3]):
            yield from _paths(v, prefix + (i,))


@st.composite
def mutated(draw, valid: dict, max_edits: int = 3):
    """``valid`` with 1..max_edits edits: a key or item removed, a value replaced by any JSON value, or
    an extra key added, anywhere in the tree."""
    obj = copy.deepcopy(valid)
    for _ in range(draw(st.integers(1, max_edits))):
        paths = [p for p in _paths(obj) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = obj
        for k in path[:-1]:
            parent = parent[k]
        op = draw(st.sampled_from(["delete", "replace", "extra"]))
        if op == "delete":
            del parent[path[-1]]
        elif op == "replace":
            parent[path[-1]] = draw(json_values)
        elif isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=8))] = draw(json_values)
    return obj


@st.composite
def damaged_bytes(draw, valid: bytes):
    """Random bytes, ``valid`` truncated, or ``valid`` with a few bytes overwritten."""
    kind = draw(st.sampled_from(["random", "truncated", "flipped"]))
    if kind == "random":
        return draw(st.binary(max_size=2048))
    if kind == "truncated":
        return valid[: draw(st.integers(0, max(0, len(valid) - 1)))]
    data = bytearray(valid)
    for _ in range(draw(st.integers(1, 8))):
        if data:
            data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
    return bytes(data)
