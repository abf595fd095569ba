"""The actions' LRU cache: built once per key, bounded, least recently used dropped first."""

import doctest

import eqcheck.actions.cache as cache_module
from eqcheck.actions.cache import LRU


def test_doctest():
    r = doctest.testmod(cache_module)
    assert r.attempted > 0 and r.failed == 0


def test_builds_once_and_stays_bounded():
    calls = []
    c = LRU(3)
    for k in [0, 1, 2, 0, 3, 0, 4]:
        c.get(k, lambda k=k: calls.append(k) or k * 10)
    assert calls == [0, 1, 2, 3, 4]          # 0 was reused, never rebuilt
    assert len(c) == 3 and 0 in c and 1 not in c and 2 not in c  # 1 and 2 were the least recent
