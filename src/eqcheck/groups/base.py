"""The group interface shared by C_N, SO(2) and SO(3): :class:`Group` and its :class:`Element`.

A group ``G`` has an identity ``e``, a composition ``compose(a, b) = ab`` and inverses, such that

.. math::  (ab)c = a(bc), \\qquad a e = e a = a, \\qquad a a^{-1} = a^{-1} a = e,

and every element has a ``matrix`` (its defining representation, float64) with
``(ab).matrix == a.matrix @ b.matrix``. Elements are frozen and hashable: they are keys of caches
(representation matrices, sampling grids) and the labels of check results.

Example:

>>> from eqcheck.groups import C
>>> g = C(8).element(index=1)
>>> g.label
'C8[1] (45°)'
>>> (g * g).label
'C8[2] (90°)'
>>> g.inverse().index
7
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import torch

from eqcheck.errors import EqcheckError, InvalidArgument

__all__ = ["Group", "Element", "as_generator", "format_degrees", "balanced_parities", "off_quarter_turns", "on_cube"]


def format_degrees(radians: float) -> str:
    """``radians`` as text in degrees with the ° sign: ``45°``, ``22.5°``, ``1e-06°``."""
    deg = math.degrees(radians)
    if abs(deg - round(deg)) < 1e-9:
        return f"{int(round(deg))}°"
    return f"{deg:.6g}°"


def balanced_parities(n: int, generator: Any = None) -> list[int]:
    """``n`` parities, ``n // 2`` of them ``-1`` (and one more with probability 1/2 when ``n`` is
    odd), in a random order: each entry is still a fair coin, but a sample of two or more always
    meets both cosets of a group with reflections or the inversion."""
    gen = as_generator(generator)
    signs = [-1] * (n // 2) + [1] * (n // 2)
    if n % 2:
        signs.append(-1 if int(torch.randint(0, 2, (1,), generator=gen)) else 1)
    order = torch.randperm(n, generator=gen).tolist()
    return [signs[i] for i in order]


def off_quarter_turns(theta: float, atol: float = 1e-9) -> bool:
    """True when the angle ``theta`` is not a multiple of 90 degrees (within ``atol`` radians)."""
    k = theta / (math.pi / 2)
    return abs(k - round(k)) * (math.pi / 2) > atol


def on_cube(matrix: torch.Tensor, atol: float = 1e-9) -> bool:
    """True when an orthogonal 3x3 ``matrix`` is one of the cube's 48 symmetries (entries 0 or +-1)."""
    m = matrix.abs()
    return bool(((m < atol) | ((m - 1).abs() < atol)).all())


def as_generator(generator: Any) -> torch.Generator | None:
    """Normalise a ``generator`` argument: ``None``, an ``int`` seed or a ``torch.Generator``."""
    if generator is None or isinstance(generator, torch.Generator):
        return generator
    if isinstance(generator, int) and not isinstance(generator, bool):
        g = torch.Generator()
        g.manual_seed(generator)
        return g
    raise InvalidArgument(
        f"generator must be None, an int seed or a torch.Generator, got {generator!r} "
        f"of type {type(generator).__name__}"
    )


@dataclass(frozen=True, eq=True)
class Element:
    """One group element: ``group`` and a canonical hashable ``key``.

    The key is the index (C_N), the angle in radians in ``[0, 2*pi)`` (SO(2)), or the unit
    quaternion ``(w, x, y, z)`` with ``w >= 0`` (SO(3)). Build elements through the group
    (``G.element(...)``, ``G.identity()``, ``G.sample(...)``), not directly.
    """

    group: "Group"
    key: Any

    # Parametrisations (delegated to the group, which knows its key).
    @property
    def radians(self) -> float | None:
        """The rotation angle in ``[0, 2*pi)``; for SO(3) only when the axis is +-z, else ``None``."""
        return self.group._radians(self)

    @property
    def degrees(self) -> float | None:
        """:attr:`radians` in degrees (``None`` where :attr:`radians` is ``None``)."""
        r = self.radians
        return None if r is None else math.degrees(r)

    @property
    def index(self) -> int:
        """The index ``k`` of a C_N element (angle ``2*pi*k/N``); raises for other groups."""
        return self.group._index(self)

    @property
    def matrix(self) -> torch.Tensor:
        """The defining representation, a new float64 CPU tensor: 2x2 ``R(theta)`` or 3x3."""
        return self.group._matrix(self)

    @property
    def quaternion(self) -> tuple[float, float, float, float]:
        """The unit quaternion ``(w, x, y, z)``, ``w >= 0`` (SO(3); planar groups: about z)."""
        return self.group._quaternion(self)

    @property
    def parity(self) -> int:
        """``+1`` for rotations, ``-1`` for reflections and inversions (the sign of the determinant
        of the orthogonal part; a permutation's sign for S_n)."""
        return self.group._parity(self)

    @property
    def translation(self) -> torch.Tensor | None:
        """The translation vector of a Euclidean motion (float64), ``None`` for other groups."""
        return self.group._translation(self)

    @property
    def label(self) -> str:
        """Human-readable text, e.g. ``"C8[1] (45°)"``, ``"SO(2) (30°)"``, ``"SO(3) (90° about x)"``."""
        return self.group._label(self)

    @property
    def is_identity(self) -> bool:
        """True for the identity (exactly, for C_N; angle below 1e-12 rad for SO(2)/SO(3))."""
        return self.group._is_identity(self)

    # Group operations as methods, for convenience.
    def __mul__(self, other: "Element") -> "Element":
        if not isinstance(other, Element):
            return NotImplemented
        return self.group.compose(self, other)

    def inverse(self) -> "Element":
        """``self`` inverted in its group."""
        return self.group.inverse(self)

    def __pow__(self, n: int) -> "Element":
        from eqcheck.errors import check_int

        n = check_int(n, "exponent")
        result = self.group.identity()
        base = self if n >= 0 else self.inverse()
        for _ in range(abs(n)):
            result = self.group.compose(result, base)
        return result

    def __repr__(self) -> str:
        return f"<Element {self.label}>"

    def __str__(self) -> str:
        return self.label


class Group(ABC):
    """A group of rotations with a defining matrix representation.

    Subclasses set ``name``, ``is_finite``, ``order`` (int or ``None``) and ``matrix_size``, and
    implement the abstract methods. Instances come from cached factories (``C(N)``, ``SO2()``,
    ``SO3()``) and compare equal by ``name``.
    """

    name: str
    is_finite: bool
    order: int | None
    matrix_size: int

    # --- the group law ---------------------------------------------------------------------
    @abstractmethod
    def identity(self) -> Element:
        """The identity element ``e``."""

    @abstractmethod
    def _compose_keys(self, a: Any, b: Any) -> Any: ...

    @abstractmethod
    def _inverse_key(self, a: Any) -> Any: ...

    def compose(self, a: Element, b: Element) -> Element:
        """The product ``ab`` ("a after b"): ``(ab).matrix == a.matrix @ b.matrix``."""
        a = self._own(a, "compose: first argument")
        b = self._own(b, "compose: second argument")
        return Element(self, self._compose_keys(a.key, b.key))

    def inverse(self, a: Element) -> Element:
        """The inverse ``a^-1``: ``compose(a, inverse(a)) == identity()``."""
        a = self._own(a, "inverse: argument")
        return Element(self, self._inverse_key(a.key))

    def elements(self) -> list[Element]:
        """All elements, identity first (finite groups only; raises :class:`EqcheckError`)."""
        raise EqcheckError(
            f"{self.name} is infinite and has no element list; use {self.name}.sample(n) or "
            f"eqcheck.strategies.elements({self.name}) instead"
        )

    @abstractmethod
    def sample(self, n: int, generator: Any = None) -> list[Element]:
        """``n`` elements drawn from the Haar (uniform) measure; ``generator``: seed or torch.Generator."""

    @abstractmethod
    def element(self, **parametrisation: Any) -> Element:
        """An element from exactly one named parametrisation (``index=``, ``radians=``, ...)."""

    def special_elements(self) -> list[Element]:
        """Elements worth checking first: the identity and the rotations by multiples of 90 degrees."""
        return [self.identity()]

    def generated(self, elements: list[Element], limit: int) -> set[Any] | None:
        """The keys of the subgroup ``elements`` generate (finite groups), or None past ``limit``
        elements: breadth first from the identity, multiplying by each element on the right."""
        gens = [self._own(g, "generated").key for g in elements]
        ident = self.identity().key
        seen = {ident}
        frontier = [ident]
        while frontier:
            nxt = []
            for a in frontier:
                for g in gens:
                    b = self._compose_keys(a, g)
                    if b not in seen:
                        seen.add(b)
                        nxt.append(b)
                        if len(seen) > limit:
                            return None
            frontier = nxt
        return seen

    def generators(self) -> list[Element]:
        """A generating set (finite groups): every element is a product of these. The default
        elements of a check include them, and a check's coverage says which of them the checked
        elements generate. Continuous groups return ``[]``: their coverage is :meth:`coverage_kinds`."""
        if not self.is_finite:
            return []
        from eqcheck.groups.generators import greedy_generators

        return greedy_generators(self)

    def coverage_kinds(self) -> list[tuple[str, Any]]:
        """The kinds of element a check of a continuous group must include to cover it, each
        ``(words, predicate(element) -> bool)`` (e.g. O(3): a rotation, an improper element)."""
        return [("an element other than the identity", lambda g: not g.is_identity)]

    # --- membership and embeddings ---------------------------------------------------------
    def __contains__(self, g: object) -> bool:
        return isinstance(g, Element) and g.group == self

    def coerce(self, g: Element) -> Element:
        """``g`` as an element of this group.

        Own elements pass through. Elements of other groups are carried over by the canonical
        embeddings ``C_M -> C_N`` (M divides N), ``C_N -> SO(2) -> SO(3)`` (``theta -> R(theta) ->
        Rz(theta)``), or by equal angle (an SO(2) element whose angle is a multiple of 2*pi/N,
        within 1e-9 rad, becomes that C_N element). Anything else raises :class:`InvalidArgument`.
        """
        if not isinstance(g, Element):
            raise InvalidArgument(
                f"expected a group element of {self.name} (an eqcheck.groups.Element), got {g!r} "
                f"of type {type(g).__name__}; build one with {self.name}.element(...)"
            )
        if g.group == self:
            return g
        converted = self._from_other(g)
        if converted is None:
            raise InvalidArgument(
                f"expected an element of {self.name}, got {g.label} of {g.group.name}, which does not "
                f"embed into {self.name}; sample elements of {self.name} instead"
            )
        return converted

    def _from_other(self, g: Element) -> Element | None:
        return None

    def embeds_into(self, other: "Group") -> bool:
        """True when :meth:`coerce` of ``other`` accepts every element of this group
        (``C_M -> C_N`` for M dividing N, ``C_N -> SO(2) -> SO(3)``, and every group into itself)."""
        return other == self

    def _own(self, g: Any, what: str) -> Element:
        if not isinstance(g, Element) or g.group != self:
            found = g.label + " of " + g.group.name if isinstance(g, Element) else repr(g)
            raise InvalidArgument(f"{what}: expected an element of {self.name}, got {found}")
        return g

    # --- parametrisations (overridden where they exist) -----------------------------------
    def _radians(self, g: Element) -> float | None:
        return None

    def _index(self, g: Element) -> int:
        raise EqcheckError(
            f"{g.label} has no index: only elements of a cyclic group C_N have one; use .radians"
        )

    def _quaternion(self, g: Element) -> tuple[float, float, float, float]:
        r = self._radians(g)
        if r is None:  # pragma: no cover - SO(3) overrides
            raise EqcheckError(f"{g.label} has no quaternion")
        return (math.cos(r / 2), 0.0, 0.0, math.sin(r / 2))

    def _parity(self, g: Element) -> int:
        return 1

    def _translation(self, g: Element) -> torch.Tensor | None:
        return None

    @abstractmethod
    def _matrix(self, g: Element) -> torch.Tensor: ...

    @abstractmethod
    def _label(self, g: Element) -> str: ...

    @abstractmethod
    def _is_identity(self, g: Element) -> bool: ...

    # --- identity of the group object ------------------------------------------------------
    def __eq__(self, other: object) -> bool:
        return isinstance(other, Group) and type(other) is type(self) and other.name == self.name

    def __hash__(self) -> int:
        return hash((type(self).__name__, self.name))

    def __repr__(self) -> str:
        return self.name

    def _check_n(self, n: Any) -> int:
        from eqcheck.errors import check_positive_int

        return check_positive_int(n, "n", minimum=0)


def one_parametrisation(group_name: str, allowed: tuple[str, ...], given: dict[str, Any]) -> tuple[str, Any]:
    """The single named parametrisation in ``given`` (raises :class:`InvalidArgument` otherwise)."""
    unknown = sorted(set(given) - set(allowed))
    if unknown:
        raise InvalidArgument(
            f"{group_name}.element() got unknown parametrisation {unknown[0]}=...; "
            f"use one of {', '.join(a + '=' for a in allowed)}"
        )
    present = [(k, v) for k, v in given.items() if v is not None]
    if len(present) != 1:
        raise InvalidArgument(
            f"{group_name}.element() needs exactly one of {', '.join(a + '=' for a in allowed)}, "
            f"got {len(present)}: {sorted(k for k, _ in present)}"
        )
    return present[0]


def rotation_matrix_2d(theta: float) -> torch.Tensor:
    """``R(theta) = [[cos, -sin], [sin, cos]]`` (counter-clockwise), float64."""
    c, s = math.cos(theta), math.sin(theta)
    return torch.tensor([[c, -s], [s, c]], dtype=torch.float64)


def angle_from_matrix_2d(group_name: str, matrix: Any, atol: float = 1e-6) -> float:
    """The angle of a 2x2 rotation matrix (validated: orthogonal, det +1, within ``atol``)."""
    m = torch.as_tensor(matrix, dtype=torch.float64).detach().cpu()
    if m.shape != (2, 2):
        raise InvalidArgument(
            f"{group_name}.element(matrix=...) expects a 2x2 rotation matrix, got shape {tuple(m.shape)}"
        )
    err = float((m.T @ m - torch.eye(2, dtype=torch.float64)).abs().max())
    det = float(torch.linalg.det(m))
    if err > atol or abs(det - 1) > atol:
        raise InvalidArgument(
            f"{group_name}.element(matrix=...) expects a rotation (orthogonal, det +1), got "
            f"|M^T M - I|max={err:.3g} and det={det:.6g}"
        )
    return math.atan2(float(m[1, 0]), float(m[0, 0]))


def normalise_angle(theta: float) -> float:
    """``theta`` reduced to ``[0, 2*pi)`` (with -0.0 and values rounding to 2*pi mapped to 0.0)."""
    r = math.fmod(theta, 2 * math.pi)
    if r < 0:
        r += 2 * math.pi
    if r >= 2 * math.pi or r == 0.0:
        r = 0.0
    return r
