import types

import eqhand.data as data
import eqhand.hand as hand
import eqhand.render as render


def test_all_lists_exactly_the_public_names():
    for mod in (hand, render, data):
        names = {n for n, v in vars(mod).items()
                 if not n.startswith(("_", "@")) and not isinstance(v, types.ModuleType) and n != "annotations"}
        assert set(mod.__all__) == names, (mod.__name__, set(mod.__all__) ^ names)
