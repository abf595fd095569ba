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

__version__ = "0.1.0"

# name -> the module that defines it
_EXPORTS: dict[str, str] = {
    # measuring, asserting, formatting
    "check_equivariance": "eqcheck.check",
    "assert_equivariant": "eqcheck.check",
    "format_result": "eqcheck.check",
    "CheckSettings": "eqcheck.settings",
    "trace_equivariance": "eqcheck.blame",
    "lie_derivative": "eqcheck.lie",
    "lie_derivative_layers": "eqcheck.lie",
    "compare_precision": "eqcheck.precision",
    # results and tolerances
    "CheckResult": "eqcheck.result",
    "ElementError": "eqcheck.result",
    "Precision": "eqcheck.result",
    "TraceResult": "eqcheck.result",
    "LayerError": "eqcheck.result",
    "LieResult": "eqcheck.result",
    "Tolerance": "eqcheck.tolerance",
    "tolerance_for": "eqcheck.tolerance",
    "machine_epsilon": "eqcheck.tolerance",
    "recording": "eqcheck.collect",
    "record": "eqcheck.collect",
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
    "refinement_verdict": "eqcheck.refinement",
    "check_refined": "eqcheck.refinement",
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


def __getattr__(name: str) -> object:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'eqcheck' has no attribute {name!r}")
    value = getattr(_importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
