"""eqcheck: prove or refute the equivariance of a network.

``f(rho_in(g) x) == rho_out(g) f(x)`` for every group element ``g``: eqcheck measures both sides,
tells exact group elements (pixel permutations) from approximate ones (interpolated rotations),
rounding from breakage (float32 vs float64), and names the first layer that breaks.

>>> import torch, eqcheck
>>> rot = eqcheck.ImageRotation(eqcheck.C(4))
>>> eqcheck.check_equivariance(torch.nn.Identity(), torch.rand(1, 1, 5, 5), rot, rot).status
'passed'

The names below are re-exported from their modules and imported on first use, so that
``import eqcheck`` (which the pytest plugin does in every run) stays cheap and never imports escnn
(that would switch jax to float64 process-wide).
"""

import importlib as _importlib
import importlib.abc
import importlib.machinery
import sys as _sys

__version__ = "0.2.0"

# name -> the module that defines it
_EXPORTS: dict[str, str] = {
    # measuring, asserting, formatting
    "check_equivariance": "eqcheck.check.api",
    "assert_equivariant": "eqcheck.check.api",
    "format_result": "eqcheck.check.api",
    "CheckSettings": "eqcheck.check.settings",
    "Labels": "eqcheck.check.settings",
    "trace_equivariance": "eqcheck.diagnose.blame",
    "declare": "eqcheck.check.declarations",
    "lie_derivative": "eqcheck.diagnose.lie",
    "lie_derivative_layers": "eqcheck.diagnose.lie",
    "compare_precision": "eqcheck.check.precision",
    # results and tolerances
    "CheckResult": "eqcheck.results.checks",
    "ElementRecord": "eqcheck.results.checks",
    "LayerRecord": "eqcheck.results.checks",
    "FieldRecord": "eqcheck.results.checks",
    "Figures": "eqcheck.results.figures",
    # round two's names of the records (they are records, not exceptions)
    "ElementError": "eqcheck.results.checks",
    "FieldError": "eqcheck.results.checks",
    "Precision": "eqcheck.results.checks",
    "TraceResult": "eqcheck.results.checks",
    "LayerError": "eqcheck.results.checks",
    "LieResult": "eqcheck.results.checks",
    "Tolerance": "eqcheck.check.tolerance",
    "tolerance_for": "eqcheck.check.tolerance",
    "machine_epsilon": "eqcheck.check.tolerance",
    "recording": "eqcheck.results.recorder",
    "record": "eqcheck.results.recorder",
    # groups, representations, actions
    "C": "eqcheck.groups",
    "SO2": "eqcheck.groups",
    "SO3": "eqcheck.groups",
    "Group": "eqcheck.groups",
    "Element": "eqcheck.groups",
    "D": "eqcheck.groups",
    "O2": "eqcheck.groups",
    "O3": "eqcheck.groups",
    "S": "eqcheck.groups",
    "E": "eqcheck.groups",
    "DirectProduct": "eqcheck.groups",
    "parse_group": "eqcheck.groups",
    "Representation": "eqcheck.representations",
    "parse_rep": "eqcheck.representations",
    "sign": "eqcheck.representations",
    "outer": "eqcheck.representations",
    "pullback": "eqcheck.representations",
    "wigner_d": "eqcheck.representations",
    "trivial": "eqcheck.representations",
    "regular": "eqcheck.representations",
    "irrep": "eqcheck.representations",
    "vector": "eqcheck.representations",
    "Action": "eqcheck.actions",
    "ImageRotation": "eqcheck.actions",
    "FieldTypeAction": "eqcheck.actions",
    "RepAction": "eqcheck.actions",
    "PointsRotation": "eqcheck.actions",
    "Pair": "eqcheck.actions",
    "Trivial": "eqcheck.actions",
    "Structured": "eqcheck.actions",
    "ImageToMesh": "eqcheck.actions",
    # exact-by-construction inputs, summaries, refinement verdicts
    "BandLimitedField": "eqcheck.inputs",
    "AngularMoment": "eqcheck.inputs",
    "check_rendered": "eqcheck.inputs",
    "refinement_verdict": "eqcheck.inputs.refinement",
    "check_refined": "eqcheck.inputs.refinement",
    "ImageReflection": "eqcheck.actions",
    "VoxelRotation": "eqcheck.actions",
    "Positions": "eqcheck.actions",
    "Vectors": "eqcheck.actions",
    "PseudoVectors": "eqcheck.actions",
    "NodePermutation": "eqcheck.actions",
    "EdgePermutation": "eqcheck.actions",
    "EdgeIndexPermutation": "eqcheck.actions",
    "ProductAction": "eqcheck.actions",
    "Octahedral": "eqcheck.groups",
    "from_escnn": "eqcheck.interop.escnn",
    # errors
    "EqcheckError": "eqcheck.errors",
    "InvalidArgument": "eqcheck.errors",
    "ShapeMismatch": "eqcheck.errors",
}

__all__ = list(_EXPORTS)

#: Round two's flat module paths, kept as aliases of their new rooms (docs/ARCHITECTURE.md):
#: ``import eqcheck.refinement`` gives the module ``eqcheck.inputs.refinement`` itself.
_MOVED: dict[str, str] = {
    "eqcheck.loop": "eqcheck.check.run",
    "eqcheck.formatting": "eqcheck.check.message",
    "eqcheck.settings": "eqcheck.check.settings",
    "eqcheck.declarations": "eqcheck.check.declarations",
    "eqcheck.elements": "eqcheck.check.elements",
    "eqcheck.measure": "eqcheck.check.measure",
    "eqcheck.precision": "eqcheck.check.precision",
    "eqcheck.tolerance": "eqcheck.check.tolerance",
    "eqcheck.result": "eqcheck.results.checks",
    "eqcheck.layer_result": "eqcheck.results.layers",
    "eqcheck.collect": "eqcheck.results.recorder",
    "eqcheck.jsonnum": "eqcheck.results.jsonnum",
    "eqcheck.blame": "eqcheck.diagnose.blame",
    "eqcheck.lie": "eqcheck.diagnose.lie",
    "eqcheck.summaries": "eqcheck.inputs.summaries",
    "eqcheck.refinement": "eqcheck.inputs.refinement",
    "eqcheck.group_strategies": "eqcheck.strategies.groups",
    "eqcheck.runtime": "eqcheck.util.runtime",
    "eqcheck.trees": "eqcheck.util.trees",
    "eqcheck.atomic": "eqcheck.util.atomic",
}


class _MovedModules(_importlib.abc.MetaPathFinder, _importlib.abc.Loader):
    """Resolves an old path of :data:`_MOVED` to the very module object of its new room."""

    def find_spec(self, name, path=None, target=None):  # noqa: D102
        if name not in _MOVED:
            return None
        return _importlib.machinery.ModuleSpec(name, self)

    def create_module(self, spec):  # noqa: D102
        return _importlib.import_module(_MOVED[spec.name])

    def exec_module(self, module):  # noqa: D102  (the new room already ran)
        return None


if not any(isinstance(f, _MovedModules) for f in _sys.meta_path):
    _sys.meta_path.append(_MovedModules())


def __getattr__(name: str) -> object:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'eqcheck' has no attribute {name!r}")
    value = getattr(_importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
