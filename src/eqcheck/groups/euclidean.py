"""Euclidean groups E(n) = O(n) ⋉ R^n and SE(n) = SO(n) ⋉ R^n: rigid motions ``x -> R x + t``.

Element ``(r, t)``: an element ``r`` of the rotation group (O(2)/O(3), or SO(2)/SO(3) for SE(n))
with orthogonal matrix ``R``, and a translation ``t in R^n``. "Rotations x translations" is a
semidirect product, since rotating moves translations:

.. math::  (r_a, t_a)(r_b, t_b) = (r_a r_b,\\; R_a t_b + t_a), \\qquad (r, t)^{-1} = (r^{-1}, -R^\\top t),

with the homogeneous matrix ``[[R, t], [0, 1]]`` as defining representation (``matrix_size = n+1``).
Translations are not compact: ``sample`` draws ``t`` uniformly in the box ``[-box, box]^n`` the
user sets (default 1, in the units of the data), the rotation from its Haar measure. Positions
transform by the whole motion, relative vectors and forces by ``R`` only (``eqcheck.actions.translation``).

>>> G = E(3, box=2.0)
>>> g = G.element(translation=(1.0, 0.0, 0.0), rotation=G.rotations.element(degrees=90))
>>> g.label, g.translation.tolist()
('E(3, box=2) (90° about z, t=[1, 0, 0])', [1.0, 0.0, 0.0])
>>> (g * g.inverse()).is_identity
True
"""

from __future__ import annotations

import functools
import math
from typing import Any

import torch

from eqcheck.errors import InvalidArgument, check_finite_float, check_one_of
from eqcheck.groups.base import Element, Group, as_generator
from eqcheck.groups.o2 import O2
from eqcheck.groups.o3 import O3
from eqcheck.groups.so2 import SO2
from eqcheck.groups.so3 import SO3

__all__ = ["EuclideanGroup", "E"]

TRANSLATION_ATOL = 1e-12


def _fmt(v: float) -> str:
    return f"{v:.4g}" if v != 0 else "0"


class EuclideanGroup(Group):
    """E(n) or SE(n) with a sampling box; build it with :func:`E`."""

    is_finite = False
    order = None

    def __init__(self, n: int, box: float, reflections: bool):
        self.n = n
        self.box = box
        self.reflections = reflections
        self.rotations: Group = {(2, True): O2, (2, False): SO2, (3, True): O3, (3, False): SO3}[(n, reflections)]()
        self.matrix_size = n + 1
        base = f"{'' if reflections else 'S'}E({n}"
        self.name = base + (")" if box == 1.0 else f", box={box:g})")

    def __reduce__(self):
        return (E, (self.n, self.box, self.reflections))

    def identity(self) -> Element:
        return Element(self, (self.rotations.identity().key, (0.0,) * self.n))

    def _rot(self, rot_key: Any) -> Element:
        return Element(self.rotations, rot_key)

    def _R(self, rot_key: Any) -> torch.Tensor:
        return self._rot(rot_key).matrix

    def _compose_keys(self, a: Any, b: Any) -> Any:
        t = self._R(a[0]) @ torch.tensor(b[1], dtype=torch.float64) + torch.tensor(a[1], dtype=torch.float64)
        return (self.rotations.compose(self._rot(a[0]), self._rot(b[0])).key, tuple(float(v) + 0.0 for v in t))

    def _inverse_key(self, a: Any) -> Any:
        t = -(self._R(a[0]).T @ torch.tensor(a[1], dtype=torch.float64))
        return (self.rotations.inverse(self._rot(a[0])).key, tuple(float(v) + 0.0 for v in t))

    def sample(self, n: int, generator: Any = None) -> list[Element]:
        """``n`` motions: Haar rotations, translations uniform in ``[-box, box]^n``."""
        n = self._check_n(n)
        gen = as_generator(generator)
        rots = self.rotations.sample(n, generator=gen)
        ts = (2 * torch.rand(n, self.n, generator=gen, dtype=torch.float64) - 1) * self.box
        return [Element(self, (r.key, tuple(float(v) for v in t))) for r, t in zip(rots, ts)]

    def element(self, *, rotation: Any = None, translation: Any = None, matrix: Any = None, **unknown: Any) -> Element:
        """The motion ``x -> R x + t`` from ``rotation=`` (an element of :attr:`rotations` or of a
        subgroup; default the identity) and ``translation=`` (n numbers; default 0), or from a
        homogeneous ``(n+1)x(n+1)`` ``matrix=``."""
        if unknown:
            raise InvalidArgument(f"{self.name}.element() got unknown parametrisation {sorted(unknown)[0]}=...; "
                                  f"use rotation=, translation= or matrix=")
        if matrix is not None:
            if rotation is not None or translation is not None:
                raise InvalidArgument(f"{self.name}.element(matrix=...) takes no rotation= or translation=")
            m = torch.as_tensor(matrix, dtype=torch.float64)
            if m.shape != (self.n + 1, self.n + 1):
                raise InvalidArgument(f"{self.name}.element(matrix=...) expects a homogeneous {self.n + 1}x{self.n + 1} "
                                      f"matrix [[R, t], [0, 1]], got shape {tuple(m.shape)}")
            rotation = self.rotations.element(matrix=m[: self.n, : self.n])
            translation = m[: self.n, self.n].tolist()
        r = self.rotations.identity() if rotation is None else self.rotations.coerce(rotation)
        t = (0.0,) * self.n if translation is None else translation
        try:
            t = tuple(check_finite_float(v, "translation entry") for v in t)
        except TypeError as exc:
            raise InvalidArgument(f"{self.name}: translation must be {self.n} numbers, got {translation!r}") from exc
        if len(t) != self.n:
            raise InvalidArgument(f"{self.name}: translation must be {self.n} numbers, got {len(t)}: {translation!r}")
        return Element(self, (r.key, tuple(v + 0.0 for v in t)))

    def rotation_part(self, g: Element) -> Element:
        """The element ``r`` of :attr:`rotations` in ``g = (r, t)`` (the homomorphism E(n) -> O(n))."""
        return Element(self.rotations, self._own(g, "rotation_part").key[0])

    def coverage_kinds(self) -> list[tuple[str, Any]]:
        """A pure translation, a motion that rotates, and the rotation group's own kinds (on the
        rotation part: e.g. a reflection for E(n))."""
        kinds = [("a pure translation", lambda g: self.rotation_part(g).is_identity
                  and max(abs(v) for v in g.key[1]) > TRANSLATION_ATOL),
                 ("a motion that rotates (its linear part is not the identity)",
                  lambda g: not self.rotation_part(g).is_identity)]
        for words, pred in self.rotations.coverage_kinds():
            kinds.append((f"{words} (rotation part)", lambda g, pred=pred: pred(self.rotation_part(g))))
        return kinds

    def special_elements(self) -> list[Element]:
        """The rotations' special elements (no translation), then ``box`` along each axis, then both."""
        out = [Element(self, (r.key, (0.0,) * self.n)) for r in self.rotations.special_elements()]
        for i in range(self.n):
            t = tuple(self.box if j == i else 0.0 for j in range(self.n))
            out.append(Element(self, (self.rotations.identity().key, t)))
        turn = self.rotations.special_elements()[1]
        out.append(Element(self, (turn.key, tuple(self.box / (k + 2) for k in range(self.n)))))
        return out

    def _from_other(self, g: Element) -> Element | None:
        if isinstance(g.group, EuclideanGroup) and g.group.n == self.n and g.group.rotations.embeds_into(self.rotations):
            return Element(self, (self.rotations.coerce(Element(g.group.rotations, g.key[0])).key, g.key[1]))
        try:
            r = self.rotations.coerce(g)
        except InvalidArgument:
            return None
        return Element(self, (r.key, (0.0,) * self.n))

    def embeds_into(self, other: Group) -> bool:
        return isinstance(other, EuclideanGroup) and other.n == self.n and self.rotations.embeds_into(other.rotations)

    def _parity(self, g: Element) -> int:
        return self._rot(g.key[0]).parity

    def _translation(self, g: Element) -> torch.Tensor:
        return torch.tensor(g.key[1], dtype=torch.float64)

    def _matrix(self, g: Element) -> torch.Tensor:
        m = torch.eye(self.n + 1, dtype=torch.float64)
        m[: self.n, : self.n] = self._R(g.key[0])
        m[: self.n, self.n] = torch.tensor(g.key[1], dtype=torch.float64)
        return m

    def _label(self, g: Element) -> str:
        rot = self._rot(g.key[0]).label
        inner = rot.partition(" (")[2][:-1]
        return f"{self.name} ({inner}, t=[{', '.join(_fmt(v) for v in g.key[1])}])"

    def _is_identity(self, g: Element) -> bool:
        return (self._rot(g.key[0]).is_identity
                and max(abs(v) for v in g.key[1]) <= TRANSLATION_ATOL)


@functools.cache
def _euclidean(n: int, box: float, reflections: bool) -> EuclideanGroup:
    return EuclideanGroup(n, box, reflections)


def E(n: int = 3, box: float = 1.0, reflections: bool = True) -> EuclideanGroup:
    """E(n) (``reflections=True``: O(n) ⋉ R^n) or SE(n) (SO(n) ⋉ R^n), n in (2, 3), translations
    sampled in ``[-box, box]^n`` (cached per arguments)."""
    n = check_one_of(n, (2, 3), "n")
    box = check_finite_float(box, "box")
    if not box > 0 or not math.isfinite(box):
        raise InvalidArgument(f"box must be a positive number (the half-width of the sampled translations), got {box}")
    return _euclidean(n, float(box), bool(reflections))
