"""Where a run's time goes: wall-clock and process-CPU seconds summed per named part.

``with clock.part("step"): ...`` adds the block's ``time.perf_counter`` and ``time.process_time``
differences to the part's totals. The identity kept: for parts that never nest, the sum of the
parts' wall times is at most the wall time of the span that holds them (the difference is what no
part measured). :meth:`PartClock.as_dict` gives ``{part: {"wall_s", "cpu_s", "count"}}``.

CPU time is the work of the whole process (every thread): with one torch thread it is the work
done, and on a shared machine the wall time adds the wait for a core.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator

__all__ = ["PartClock"]


class PartClock:
    """Sums of wall and CPU seconds per part, in the order the parts first ran."""

    def __init__(self) -> None:
        self._wall: dict[str, float] = {}
        self._cpu: dict[str, float] = {}
        self._count: dict[str, int] = {}

    @contextlib.contextmanager
    def part(self, name: str) -> Iterator[None]:
        """Time the block as part ``name`` (added to the part's totals, also when the block raises)."""
        w, c = time.perf_counter(), time.process_time()
        try:
            yield
        finally:
            self.add(name, time.perf_counter() - w, time.process_time() - c)

    def add(self, name: str, wall_s: float, cpu_s: float = 0.0) -> None:
        """Add one measured span to part ``name``."""
        if wall_s < 0 or cpu_s < 0:
            raise ValueError(f"PartClock.add: expected non-negative seconds, found wall {wall_s}, cpu {cpu_s}")
        self._wall[name] = self._wall.get(name, 0.0) + wall_s
        self._cpu[name] = self._cpu.get(name, 0.0) + cpu_s
        self._count[name] = self._count.get(name, 0) + 1

    def wall(self, name: str) -> float:
        """The part's wall seconds so far (0 for a part that never ran)."""
        return self._wall.get(name, 0.0)

    def as_dict(self) -> dict[str, dict[str, float]]:
        """``{part: {"wall_s", "cpu_s", "count"}}``, rounded to milliseconds."""
        return {k: {"wall_s": round(self._wall[k], 3), "cpu_s": round(self._cpu[k], 3), "count": self._count[k]}
                for k in self._wall}
