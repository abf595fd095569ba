"""escnn groups and representations read directly: :func:`eqcheck_group`, :func:`escnn_element`,
:func:`from_escnn`.

The eqcheck group of an escnn gspace is matched by what its elements do to space, the gspace's
``basespace_action`` matrix ``M_e``: the eqcheck element ``g`` corresponds to the escnn element
``e`` with ``M_e == g.matrix``. Then escnn's fibre representation ``rho(e)`` and the spatial motion
``M_e`` describe the same transformation as eqcheck's action of ``g``:

============================  =====================  ==========================================
escnn gspace / fibre group    eqcheck group          element map
============================  =====================  ==========================================
``rot2dOnR2(N)``, C_N         ``C(N)``               same index (angle ``2 pi k / N``)
``rot2dOnR2(-1)``, SO(2)      ``SO2()``              same angle
``flipRot2dOnR2(N)``, D_N     ``D(N)``               equal 2x2 matrix (default axis: ``(f, k)``)
``flipRot2dOnR2(-1)``, O(2)   ``O2()``               equal 2x2 matrix
``flip2dOnR2()``, the mirror  ``D(1)``               equal 2x2 matrix
``rot3dOnR3``, SO(3)          ``SO3()``              equal 3x3 matrix (``param="MAT"``)
``flipRot3dOnR3``, O(3)       ``O3()``               equal 3x3 matrix (parity, rotation)
``octaOnR3`` / ``fullOctaOnR3``  ``Octahedral()`` / ``Octahedral(reflections=True)``  equal matrix
other finite 3D groups        a ``MatrixGroup`` of escnn's own matrices (``icoOnR3``, ...)
============================  =====================  ==========================================

>>> from escnn import gspaces  # doctest: +SKIP
>>> eqcheck_group(gspaces.flipRot2dOnR2(4)).name  # doctest: +SKIP
'D4'
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
import torch

from eqcheck.errors import InvalidArgument
from eqcheck.groups import O2, O3, SO2, SO3, C, CyclicGroup, D, Element, Group, MatrixGroup, Octahedral
from eqcheck.representations import Representation

__all__ = ["eqcheck_group", "escnn_element", "from_escnn", "is_escnn_representation"]


def is_escnn_representation(rep: Any) -> bool:
    """True for an escnn ``group.Representation`` (checked without importing escnn)."""
    return type(rep).__module__.startswith("escnn.") and hasattr(rep, "group") and hasattr(rep, "size") \
        and hasattr(rep, "irreps")


def _basespace(gspace: Any, e: Any) -> np.ndarray:
    return np.asarray(gspace.basespace_action(e), dtype=np.float64)


@functools.lru_cache(maxsize=None)
def _finite_table(gspace: Any) -> dict:
    return {tuple(np.round(_basespace(gspace, e), 9).reshape(-1) + 0.0): e for e in gspace.fibergroup.elements}


def eqcheck_group(gspace: Any) -> Group:
    """The eqcheck group acting like ``gspace``'s fibre group (see the module table)."""
    G = gspace.fibergroup
    kind, dim = type(G).__name__, getattr(gspace, "dimensionality", None)
    if dim == 2:
        if kind == "CyclicGroup" and int(G.order()) == 2 and np.linalg.det(_basespace(gspace, G.elements[1])) < 0:
            return _checked(gspace, D(1))  # flip2dOnR2: the mirror alone
        if kind == "CyclicGroup":
            return _checked(gspace, C(int(G.order())))
        if kind == "SO2":
            return SO2()
        if kind == "DihedralGroup":
            return _checked(gspace, D(int(G.order()) // 2))
        if kind == "O2":
            return O2()
    if dim == 3:
        if kind == "SO3":
            return SO3()
        if kind == "O3":
            return O3()
        if G.continuous:
            raise InvalidArgument(f"eqcheck has no group for the continuous escnn group {G.name} on R^3 yet; "
                                  f"use rot3dOnR3 (SO(3)) or flipRot3dOnR3 (O(3))")
        if G.name == "Octahedral":
            return Octahedral()
        if G.name == "FullOctahedral":
            return Octahedral(reflections=True)
        return _matrix_group(gspace)
    raise InvalidArgument(
        f"eqcheck reads escnn gspaces rot2dOnR2, flipRot2dOnR2, rot3dOnR3, flipRot3dOnR3 and finite 3D "
        f"groups (octaOnR3, icoOnR3, ...); got fibre group {G.name} ({kind}) on R^{dim}")


def _checked(gspace: Any, group: Group) -> Group:
    """``group`` after checking that every escnn element moves space as one of its elements does."""
    for e in gspace.fibergroup.elements:
        M = torch.from_numpy(_basespace(gspace, e))
        if not any(torch.allclose(M, g.matrix, atol=1e-9) for g in group.elements()):
            raise InvalidArgument(
                f"escnn's {gspace.fibergroup.name} on {gspace} moves space by {np.round(M.numpy(), 6).tolist()}, which is "
                f"no element of eqcheck's {group.name} (R(theta) F^f, F the mirror x -> -x); build the gspace with "
                f"its default reflection axis")
    return group


@functools.lru_cache(maxsize=None)
def _matrix_group(gspace: Any) -> MatrixGroup:
    G = gspace.fibergroup
    els = list(G.elements)
    els.sort(key=lambda e: 0 if e == G.identity else 1)
    mats = [torch.from_numpy(_basespace(gspace, e)) for e in els]
    parent = "SO(3)" if all(float(torch.linalg.det(m)) > 0 for m in mats) else "O(3)"
    return MatrixGroup(G.name, mats, parent)


def escnn_element(gspace: Any, g: Element) -> Any:
    """The element of ``gspace.fibergroup`` that moves space as ``g`` does (``M_e == g.matrix``)."""
    G = gspace.fibergroup
    kind = type(G).__name__
    if kind == "CyclicGroup" and isinstance(g.group, CyclicGroup):
        return G.element(g.index)
    if kind == "SO2":
        return G.element(g.radians)
    M = g.matrix.numpy()
    if kind == "O2":
        if g.parity > 0:
            return G.element((0, math.atan2(M[1, 0], M[0, 0])))
        Fa = _basespace(gspace, G.element((1, 0.0)))
        R = M @ Fa  # M = R(phi) F_a and F_a^-1 = F_a
        return G.element((1, math.atan2(R[1, 0], R[0, 0])))
    if kind == "SO3":
        return G.element(M, "MAT")
    if kind == "O3":
        s = 1 if np.linalg.det(M) < 0 else 0
        return G.element((s, M * (-1 if s else 1)), "MAT")
    e = _finite_table(gspace).get(tuple(np.round(M, 9).reshape(-1) + 0.0))
    if e is None:
        raise InvalidArgument(
            f"{g.label} is not a symmetry of escnn's {G.name} as it acts on space (its reflection axis or "
            f"orientation differs); for flipRot2dOnR2 use the default axis (pi/2)")
    return e


def from_escnn(rep: Any, gspace: Any | None = None):
    """An eqcheck Representation with escnn's own matrices: ``rho(g) = rep(escnn_element(g))``.

    ``rep`` is an escnn ``Representation`` (of any group that eqcheck can map, see the module
    table); ``gspace`` is needed for the element map of groups acting on space (defaults: the
    gspace that escnn builds for the group, e.g. ``flipRot2dOnR2(N)`` for D_N).
    """
    if not is_escnn_representation(rep):
        raise InvalidArgument(f"from_escnn expects an escnn Representation, got {rep!r} of type {type(rep).__name__}")
    gspace = gspace if gspace is not None else _default_gspace(rep.group)
    group = eqcheck_group(gspace)

    def matrix(g: Element) -> torch.Tensor:
        return torch.as_tensor(np.asarray(rep(escnn_element(gspace, g))), dtype=torch.float64)

    return Representation(group, int(rep.size), matrix, f"escnn {rep.name}")


def _default_gspace(G: Any) -> Any:
    from escnn import gspaces

    kind = type(G).__name__
    table = {
        "CyclicGroup": lambda: gspaces.rot2dOnR2(int(G.order())),
        "DihedralGroup": lambda: gspaces.flipRot2dOnR2(int(G.order()) // 2),
        "SO2": lambda: gspaces.rot2dOnR2(-1),
        "O2": lambda: gspaces.flipRot2dOnR2(-1),
        "SO3": lambda: gspaces.rot3dOnR3(),
        "O3": lambda: gspaces.flipRot3dOnR3(),
    }
    if kind in table:
        return table[kind]()
    if G.name == "Octahedral":
        return gspaces.octaOnR3()
    if G.name == "FullOctahedral":
        return gspaces.fullOctaOnR3()
    if G.name == "Icosahedral":
        return gspaces.icoOnR3()
    raise InvalidArgument(f"from_escnn: pass gspace=... for a representation of {G.name}")
