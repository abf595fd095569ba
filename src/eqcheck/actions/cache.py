"""The actions' small least-recently-used cache of per-element matrices and sampling grids.

``cache.get(key, make)`` returns the value stored under ``key``, building it with ``make()`` the
first time; past ``size`` entries the least recently used one is dropped, so a long run over many
random elements keeps memory bounded.

>>> c = LRU(2)
>>> c.get("a", lambda: 1), c.get("b", lambda: 2), c.get("a", lambda: 9), len(c)
(1, 2, 1, 2)
>>> c.get("c", lambda: 3); "b" in c   # "b" was the least recently used
3
False
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any

__all__ = ["LRU"]


class LRU:
    """A bounded map from hashable keys to values built on first use."""

    def __init__(self, size: int):
        self.size = int(size)
        self._items: OrderedDict = OrderedDict()

    def get(self, key: Hashable, make: Callable[[], Any]) -> Any:
        value = self._items.get(key)
        if value is None:
            value = make()
            self._items[key] = value
            if len(self._items) > self.size:
                self._items.popitem(last=False)
        else:
            self._items.move_to_end(key)
        return value

    def __contains__(self, key: Hashable) -> bool:
        return key in self._items

    def __len__(self) -> int:
        return len(self._items)
