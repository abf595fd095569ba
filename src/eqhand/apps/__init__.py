"""eqhand's applications: the command line and what it runs on top of the library.

* :mod:`.cli`: ``eqhand`` (train, eval, compare, predict, params, data), one error boundary;
* :mod:`.demo`: ``make demo`` (synthetic data, three models trained, evaluated, reported);
* :mod:`.compare`: the paper's Tables 1-3 from trained runs;
* :mod:`.predict`: image files -> meshes, joints and overlays;
* :mod:`.parameters`: Table 3's parameter counts.

The library below (model, stages, data, training, evaluation) never imports these
(``.importlinter``).

Threads: the applications set ``OMP_WAIT_POLICY=PASSIVE`` unless the environment says otherwise,
before torch is imported (OpenMP reads it once, when torch loads it). An idle OpenMP thread then
sleeps instead of spinning, which changes no result and costs nothing measurable on a quiet
machine, and keeps a two-thread training step from collapsing when another process takes a core
(docs/PERFORMANCE.md: the EMLP step, median of 8, 2 threads with one busy process beside it:
729 ms spinning, 410 ms passive; one thread 384 ms; 272-338 ms on the quiet machine).
"""

import os as _os

_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__all__: list[str] = []
