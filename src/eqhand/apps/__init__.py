"""eqhand's applications: the command line and what it runs on top of the library.

* :mod:`.cli`: ``eqhand`` (train, eval, compare, predict, params, data), one error boundary;
* :mod:`.demo`: ``make demo`` (synthetic data, three models trained, evaluated, reported);
* :mod:`.compare`: the paper's Tables 1-3 from trained runs;
* :mod:`.predict`: image files -> meshes, joints and overlays;
* :mod:`.parameters`: Table 3's parameter counts.

The library below (model, stages, data, training, evaluation) never imports these
(``.importlinter``).
"""

__all__: list[str] = []
