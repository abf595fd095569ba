"""eqhand: a rotation-equivariant model from an RGB hand image to a 954-vertex 3D mesh.

Four stages (see ``eqhand.stages``): a C8 steerable-CNN encoder, a vector map from C8 regular
fields to SO(2) vectors, an SO(2)-equivariant 3D projection, and an SO(3)-equivariant EMLP
decoder. Rotating the input image rotates the output mesh about the camera axis.
"""

import importlib as _importlib
import importlib.abc as _importlib_abc
import importlib.machinery as _importlib_machinery
import sys as _sys

__version__ = "0.1.0"

#: Modules that moved (issue 22), old path -> new path: the old path resolves to the very module
#: object of the new one, so ``import eqhand.joints`` keeps working.
_MOVED: dict[str, str] = {
    "eqhand.joints": "eqhand.hand.joints",
}


class _MovedModules(_importlib_abc.MetaPathFinder, _importlib_abc.Loader):
    """Resolves an old path of :data:`_MOVED` to the module of its new place."""

    def find_spec(self, name, path=None, target=None):  # noqa: D102
        if name not in _MOVED:
            return None
        return _importlib_machinery.ModuleSpec(name, self)

    def create_module(self, spec):  # noqa: D102
        return _importlib.import_module(_MOVED[spec.name])

    def exec_module(self, module):  # noqa: D102  (the new module already ran)
        return None


if not any(isinstance(f, _MovedModules) for f in _sys.meta_path):
    _sys.meta_path.append(_MovedModules())
