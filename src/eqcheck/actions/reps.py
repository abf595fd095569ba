"""A representation acting on the trailing feature axes: :class:`RepAction`.

For a representation ``rho`` of dimension ``d`` and data ``x`` of shape ``(..., *shape)`` with
``prod(shape) == d`` (default ``shape = (d,)``), the action is a matrix product on the flattened
trailing axes (row-major):

.. math::  (g.x)_{..., i} = \\sum_j \\rho(g)_{ij}\\, x_{..., j}.

``rho`` is an eqcheck :class:`~eqcheck.representations.Representation`, its text
(``"O(3): 4x0e + 2x1o"``, :mod:`eqcheck.representations.parse`), an e3nn ``Irreps`` or an escnn
``Representation`` (:mod:`eqcheck.interop`), or an **emlp**
``Rep`` bound to a group (``emlp.reps.V(emlp.groups.SO(3))``, ``954 * V``, ``V**2 + V``, ...),
read directly: its matrix is ``rep.rho_dense(M)`` with ``M`` the group element's defining matrix,
``R(theta)`` for emlp ``SO(2)``, 3x3 for ``SO(3)``, ``R(theta) F^f`` / ``s R`` for ``O(2)`` / ``O(3)``
(eqcheck's ``O2()`` / ``O3()``, reflections and the inversion included), the permutation matrix for
``S(n)``, and the ``k``-th power
of emlp's cyclic shift for ``Z(n)``. Elements of C_N and SO(2) reach SO(3) reps through the
canonical embedding ``theta -> Rz(theta)``. emlp's ``SO(2)`` Lie algebra generator is
``[[0, -1], [1, 0]]``, so ``expm(theta A) = R(theta)``: the same counter-clockwise matrices.

Precision: emlp builds its matrices in float32 (its ``LazyDirectSum`` casts every block to
float32, and without jax's x64 mode everything is float32; importing escnn turns x64 on). The
adapter therefore evaluates emlp's structure itself in float64 numpy, the same formulas as emlp
(scalars ``[[1]]``, ``V``: ``M``, duals ``M^{-T}``, sums: block-diagonal, products: Kronecker,
each followed by emlp's canonical permutation), and cross-checks the first matrix of every action
against emlp's own ``rho_dense`` (to 1e-4, float32's reach). Other emlp rep classes fall back to
``rho_dense`` inside ``jax.experimental.enable_x64()``. Every matrix is cached per element.

>>> import torch
>>> from eqcheck.groups import SO2
>>> from eqcheck.representations import irrep, trivial
>>> act = RepAction(trivial(SO2()) + irrep(SO2(), 1))
>>> act(SO2().element(degrees=90), torch.tensor([[5.0, 1.0, 0.0]])).round().tolist()
[[5.0, 0.0, 1.0]]
"""

from __future__ import annotations

import contextlib
import math
from typing import Any

import numpy as np
import torch

from eqcheck.actions.base import Action
from eqcheck.actions.cache import LRU
from eqcheck.actions.pair import Pair
from eqcheck.errors import EqcheckError, InvalidArgument, ShapeMismatch
from eqcheck.groups import SO2, SO3, C, Element, Group
from eqcheck.interop.e3nn import from_e3nn, is_e3nn_irreps
from eqcheck.interop.emlp import eqcheck_group_of as _eqcheck_group_of_emlp
from eqcheck.interop.emlp import emlp_group_of, is_emlp_rep
from eqcheck.interop.escnn import from_escnn, is_escnn_representation
from eqcheck.representations import Representation, parse_rep

__all__ = ["RepAction", "e3nn_actions", "is_emlp_rep", "emlp_group_of", "text_action"]

_CACHE_SIZE = 1024


def _rho64(rep: Any, M: np.ndarray) -> np.ndarray:
    """emlp's ``rep.rho(M)`` evaluated densely in float64 (see the module docstring)."""
    from emlp.reps import product_sum_reps as ps
    from emlp.reps import representation as rr

    if isinstance(rep, rr.ScalarRep):
        return np.eye(1)
    if isinstance(rep, rr.Base):
        return np.asarray(M, dtype=np.float64)
    if isinstance(rep, rr.Dual):
        return np.linalg.inv(_rho64(rep.rep, M)).T
    if isinstance(rep, (ps.SumRep, ps.ProductRep)) and not isinstance(rep, ps.DirectProduct):
        blocks = [_rho64(r, M) for r, c in rep.reps.items() for _ in range(c)]
        if isinstance(rep, ps.SumRep):
            canonical = _block_diag(blocks)
        else:
            canonical = blocks[0]
            for b in blocks[1:]:
                canonical = np.kron(canonical, b)
        inv = np.asarray(rep.invperm)
        return canonical[np.ix_(inv, inv)]
    with _x64():
        return np.asarray(rep.rho_dense(M), dtype=np.float64)


#: The largest rep whose emlp ``rho_dense`` is evaluated to cross-check ``_rho64``: emlp compiles a
#: jax program per rep, seconds each for the decoder's 954 V; larger sums are checked part by part.
_CROSS_CHECK_MAX_DIM = 64
_CROSS_CHECKED: set[str] = set()


def _leaves(rep: Any) -> list[Any]:
    """The distinct summands of an emlp sum rep (the rep itself for anything else)."""
    from emlp.reps import product_sum_reps as ps

    if isinstance(rep, ps.SumRep) and rep.size() > _CROSS_CHECK_MAX_DIM:
        out = []
        for r in rep.reps:
            out.extend(_leaves(r))
        return out
    return [rep]


def _cross_check(rep: Any, M: np.ndarray, name: str, label: str) -> None:
    """Check ``_rho64`` against emlp's own ``rho_dense`` at one element, once per distinct rep
    (module-wide: per-layer blame builds many actions over the same reps). Sums larger than
    ``_CROSS_CHECK_MAX_DIM`` are checked summand by summand; their assembly (block diagonal in
    emlp's ``invperm`` order) is what the tests compare on small sums."""
    for leaf in _leaves(rep):
        key = f"{leaf!r}@{getattr(leaf, 'G', None)!r}"
        if key in _CROSS_CHECKED or leaf.size() > 4 * _CROSS_CHECK_MAX_DIM:
            continue
        ours = _rho64(leaf, M)
        with _x64():
            theirs = np.asarray(leaf.rho_dense(M), dtype=np.float64)
        err = float(np.abs(ours - theirs).max()) if ours.shape == theirs.shape else math.inf
        if err > 1e-4:
            raise EqcheckError(
                f"{name}: eqcheck's float64 evaluation of the emlp rep {leaf!r} disagrees with emlp's "
                f"rho_dense at {label} (max difference {err:.3g}); this is a bug in eqcheck's emlp "
                f"adapter, please report it"
            )
        _CROSS_CHECKED.add(key)


def _block_diag(blocks: list[np.ndarray]) -> np.ndarray:
    n = sum(b.shape[0] for b in blocks)
    out = np.zeros((n, n))
    i = 0
    for b in blocks:
        k = b.shape[0]
        out[i:i + k, i:i + k] = b
        i += k
    return out


def _foreign(rep: Any) -> Any:
    """An e3nn ``Irreps`` or escnn ``Representation`` as an eqcheck Representation (else unchanged)."""
    if is_e3nn_irreps(rep):
        return from_e3nn(rep)
    if is_escnn_representation(rep):
        return from_escnn(rep)
    return rep


def _x64():
    try:
        from jax.experimental import enable_x64
    except ImportError:  # pragma: no cover - newer jax
        return contextlib.nullcontext()
    return enable_x64()


class RepAction(Action):
    """``rho(g)`` acting on the flattened trailing axes of shape ``shape`` (default ``(rho.dim,)``).

    **Arguments:**

    - ``rep``: an eqcheck Representation or an emlp Rep bound to a group.
    - ``shape``: the trailing shape the representation acts on (an int or a tuple whose product is
      the dimension), e.g. ``(954, 3)`` for ``954 * V`` on vertices ``(B, 954, 3)``.
    - ``group``: the group whose elements are fed in (default: the representation's group); it
      must embed into the representation's group (e.g. ``C(8)`` for an emlp ``SO(3)`` rep).
    """

    always_exact = True

    def __init__(self, rep: Any, shape: Any = None, group: Group | None = None):
        if isinstance(rep, str):  # "O(3): 4x0e + 2x1o", "C8: regular"; a bare "4x0e + 2x1o" is of O(3)
            rep = parse_rep(rep) if ":" in rep else from_e3nn(rep)
        elif type(rep).__module__.startswith("e3nn.") or type(rep).__module__.startswith("escnn."):
            rep = _foreign(rep)
        if isinstance(rep, Representation):
            self.kind = "eqcheck"
            rep_group, dim, rep_name = rep.group, rep.dim, rep.name
        elif is_emlp_rep(rep):
            self.kind = "emlp"
            G = emlp_group_of(rep)
            if G is None and group is None:
                raise InvalidArgument(
                    f"RepAction: the emlp rep {rep} is not bound to a group; bind it, e.g. "
                    f"rep(emlp.groups.SO(3)), or pass group=..."
                )
            rep_group = _eqcheck_group_of_emlp(G) if G is not None else group
            try:
                dim = int(rep.size())
            except Exception as exc:
                raise InvalidArgument(
                    f"RepAction: cannot read the size of the emlp rep {rep} ({type(exc).__name__}); bind it "
                    f"to a group, e.g. rep(emlp.groups.SO(3))"
                ) from exc
            self._emlp_G = G
            rep_name = f"emlp {rep}"
        else:
            raise InvalidArgument(
                f"RepAction expects an eqcheck Representation or an emlp Rep, got {rep!r} of type "
                f"{type(rep).__name__}"
            )
        group = rep_group if group is None else group
        if not isinstance(group, Group):
            raise InvalidArgument(f"group must be an eqcheck Group, got {group!r}")
        if not group.embeds_into(rep_group):
            raise InvalidArgument(
                f"RepAction: elements of {group.name} do not embed into {rep_group.name}, the group of {rep_name}"
            )
        super().__init__(group)
        self.rep = rep
        self.rep_group = rep_group
        self.dim = dim
        self.shape = self._check_shape(shape, dim, rep_name)
        self.name = f"RepAction({rep_name}, dim {dim})"
        self._cache = LRU(_CACHE_SIZE)
        self._cross_checked = False

    @staticmethod
    def _check_shape(shape: Any, dim: int, rep_name: str) -> tuple[int, ...]:
        if shape is None:
            return (dim,)
        if isinstance(shape, int) and not isinstance(shape, bool):
            shape = (shape,)
        try:
            shape = tuple(int(s) for s in shape)
        except TypeError as exc:
            raise InvalidArgument(f"shape must be an int or a tuple of ints, got {shape!r}") from exc
        if math.prod(shape) != dim:
            raise InvalidArgument(
                f"shape={shape} holds {math.prod(shape)} numbers but {rep_name} has dimension {dim}; "
                f"the trailing axes must flatten to the representation's dimension"
            )
        return shape

    def validate(self, x: Any) -> None:
        if not isinstance(x, torch.Tensor):
            raise InvalidArgument(
                f"{self.name}: expected a torch.Tensor (..., {self._layout()}), got {type(x).__name__}"
            )
        k = len(self.shape)
        if x.dim() < k or tuple(x.shape[x.dim() - k:]) != self.shape:
            raise ShapeMismatch(
                f"{self.name}: expected trailing shape {self.shape} (layout (..., {self._layout()})), got shape "
                f"{tuple(x.shape)}; pass shape=... to RepAction if the features span several axes"
            )
        if not x.is_floating_point():
            raise InvalidArgument(f"{self.name}: expected a floating-point tensor, got dtype {x.dtype}")

    def _layout(self) -> str:
        return ", ".join(str(s) for s in self.shape)

    def matrix(self, g: Element) -> torch.Tensor:
        """``rho(g)``: float64 CPU tensor ``(dim, dim)``, cached per element."""
        g = self.group.coerce(g)
        return self._cache.get(g, lambda: self._checked(g))

    def _checked(self, g: Element) -> torch.Tensor:
        m = self._compute(g)
        if m.shape != (self.dim, self.dim):
            raise ShapeMismatch(
                f"{self.name}: rho({g.label}) has shape {tuple(m.shape)}, expected ({self.dim}, {self.dim})"
            )
        return m

    def _compute(self, g: Element) -> torch.Tensor:
        h = self.rep_group.coerce(g)
        if self.kind == "eqcheck":
            return self.rep(h)
        if self._emlp_G is not None and type(self._emlp_G).__name__ == "Z":
            gen = np.asarray(self._emlp_G.discrete_generators[0].to_dense(), dtype=np.float64)
            M = np.linalg.matrix_power(gen, h.index)
        else:
            M = h.matrix.numpy()
        out = _rho64(self.rep, M)
        if not self._cross_checked:
            _cross_check(self.rep, M, self.name, g.label)
            self._cross_checked = True
        return torch.from_numpy(np.array(out, dtype=np.float64, copy=True))

    def apply(self, g: Element, x: torch.Tensor) -> torch.Tensor:
        rho = self.matrix(g).to(dtype=x.dtype, device=x.device)
        lead = x.shape[: x.dim() - len(self.shape)]
        flat = x.reshape(*lead, self.dim)
        return (flat @ rho.T).reshape(x.shape)


def text_action(act: Any, what: str = "action") -> Any:
    """``act``, or the :class:`RepAction` of its text when it is a string (``"O(3): 1o"``): what
    :class:`~eqcheck.actions.Pair` and :class:`~eqcheck.actions.Structured` accept in place of an
    action. A string that names no representation is refused, saying both."""
    if not isinstance(act, str):
        return act
    try:
        return RepAction(act)
    except EqcheckError as e:
        raise InvalidArgument(
            f"{what} must be an Action or a representation's text such as 'O(3): 1o', got {act!r}, which "
            f"names no representation ({e})"
        ) from None


def e3nn_actions(module: Any, group: Group | None = None) -> tuple[Any, Any]:
    """``(in_action, out_action)`` for an e3nn module, from its irreps attributes."""
    def act(irreps: Any) -> Any:
        return RepAction(from_e3nn(irreps, group))

    out = getattr(module, "irreps_out", None)
    if out is None:
        raise InvalidArgument(f"e3nn_actions: {type(module).__name__} has no irreps_out; pass the actions yourself")
    if getattr(module, "irreps_in1", None) is not None and getattr(module, "irreps_in2", None) is not None:
        return Pair(act(module.irreps_in1), act(module.irreps_in2)), act(out)
    if getattr(module, "irreps_in", None) is None:
        raise InvalidArgument(f"e3nn_actions: {type(module).__name__} has no irreps_in (nor irreps_in1/2)")
    return act(module.irreps_in), act(out)
