"""SO(3), the rotations of space, parametrised by unit quaternions.

An element is stored as the unit quaternion ``q = (w, x, y, z)`` with ``w >= 0`` (``q`` and ``-q``
are the same rotation). ``compose(a, b)`` is the Hamilton product ``q_a q_b`` and its matrix is
``R(q_a) @ R(q_b)``; ``inverse`` is the conjugate. The Haar measure is the uniform measure on the
unit 3-sphere, sampled by normalising four standard normals.

The canonical embedding ``C_N -> SO(2) -> SO(3)`` is ``theta -> R(theta) -> Rz(theta)`` with
``Rz(a) = [[cos a, -sin a, 0], [sin a, cos a, 0], [0, 0, 1]]`` (:meth:`SO3Group.from_planar`).

>>> import math
>>> from eqcheck.groups import SO3, C
>>> g = SO3().from_planar(C(4).element(index=1))
>>> g.label
'SO(3) (90° about z)'
>>> g.matrix.round().tolist()
[[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
"""

from __future__ import annotations

import functools
import math
from typing import Any

import torch

from eqcheck.errors import InvalidArgument, check_finite_float
from eqcheck.groups.base import Element, Group, as_generator, format_degrees, on_cube, one_parametrisation

__all__ = ["SO3Group", "SO3", "quaternion_to_matrix", "matrix_to_quaternion", "canonical_quaternion"]

# Rotations by less than this angle (radians) count as the identity for ``is_identity``.
IDENTITY_ATOL = 1e-12
# An axis counts as +-z (so that ``.radians`` is defined) when |x|, |y| of q are below this.
AXIS_ATOL = 1e-12

Quaternion = tuple[float, float, float, float]


def canonical_quaternion(q: Any, what: str = "quaternion") -> Quaternion:
    """``q`` normalised to unit length with ``w >= 0`` (first non-zero of x, y, z positive if w == 0)."""
    try:
        w, x, y, z = (float(c) for c in q)
    except (TypeError, ValueError) as exc:
        raise InvalidArgument(f"{what} must be 4 numbers (w, x, y, z), got {q!r}") from exc
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if not math.isfinite(norm) or norm < 1e-12:
        raise InvalidArgument(f"{what} must be a finite non-zero quaternion (w, x, y, z), got {q!r}")
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    lead = next((c for c in (w, x, y, z) if c != 0.0), 1.0)
    if lead < 0:
        w, x, y, z = -w, -x, -y, -z
    return (w + 0.0, x + 0.0, y + 0.0, z + 0.0)  # + 0.0 turns -0.0 into 0.0


def quaternion_to_matrix(q: Quaternion) -> torch.Tensor:
    """The 3x3 float64 rotation matrix of the unit quaternion ``(w, x, y, z)``."""
    w, x, y, z = q
    return torch.tensor(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ],
        dtype=torch.float64,
    )


def matrix_to_quaternion(matrix: Any, atol: float = 1e-6) -> Quaternion:
    """The canonical unit quaternion of a 3x3 rotation matrix (validated within ``atol``)."""
    m = torch.as_tensor(matrix, dtype=torch.float64).detach().cpu()
    if m.shape != (3, 3):
        raise InvalidArgument(f"SO(3).element(matrix=...) expects a 3x3 rotation matrix, got shape {tuple(m.shape)}")
    err = float((m.T @ m - torch.eye(3, dtype=torch.float64)).abs().max())
    det = float(torch.linalg.det(m))
    if err > atol or abs(det - 1) > atol:
        raise InvalidArgument(
            f"SO(3).element(matrix=...) expects a rotation (orthogonal, det +1), got "
            f"|M^T M - I|max={err:.3g} and det={det:.6g}; a det of -1 is a reflection"
        )
    r = m.tolist()
    tr = r[0][0] + r[1][1] + r[2][2]
    # Shepperd's method: divide by the largest of the four candidate components.
    if tr > 0:
        s = 2 * math.sqrt(1 + tr)
        q = (s / 4, (r[2][1] - r[1][2]) / s, (r[0][2] - r[2][0]) / s, (r[1][0] - r[0][1]) / s)
    elif r[0][0] > r[1][1] and r[0][0] > r[2][2]:
        s = 2 * math.sqrt(1 + r[0][0] - r[1][1] - r[2][2])
        q = ((r[2][1] - r[1][2]) / s, s / 4, (r[0][1] + r[1][0]) / s, (r[0][2] + r[2][0]) / s)
    elif r[1][1] > r[2][2]:
        s = 2 * math.sqrt(1 + r[1][1] - r[0][0] - r[2][2])
        q = ((r[0][2] - r[2][0]) / s, (r[0][1] + r[1][0]) / s, s / 4, (r[1][2] + r[2][1]) / s)
    else:
        s = 2 * math.sqrt(1 + r[2][2] - r[0][0] - r[1][1])
        q = ((r[1][0] - r[0][1]) / s, (r[0][2] + r[2][0]) / s, (r[1][2] + r[2][1]) / s, s / 4)
    return canonical_quaternion(q)


def _hamilton(a: Quaternion, b: Quaternion) -> Quaternion:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def _axis_angle(q: Quaternion) -> tuple[float, tuple[float, float, float]]:
    w, x, y, z = q
    v = math.sqrt(x * x + y * y + z * z)
    angle = 2 * math.atan2(v, w)
    axis = (x / v, y / v, z / v) if v > 0 else (0.0, 0.0, 1.0)
    return angle, axis


class SO3Group(Group):
    """SO(3); build it with :func:`SO3`."""

    name = "SO(3)"
    is_finite = False
    order = None
    matrix_size = 3

    def __reduce__(self):
        return (SO3, ())

    def identity(self) -> Element:
        return Element(self, (1.0, 0.0, 0.0, 0.0))

    def _compose_keys(self, a: Quaternion, b: Quaternion) -> Quaternion:
        return canonical_quaternion(_hamilton(a, b))

    def _inverse_key(self, a: Quaternion) -> Quaternion:
        w, x, y, z = a
        return canonical_quaternion((w, -x, -y, -z))

    def sample(self, n: int, generator: Any = None) -> list[Element]:
        """``n`` Haar-random rotations: normalised 4D standard normals as unit quaternions."""
        n = self._check_n(n)
        q = torch.randn(n, 4, generator=as_generator(generator), dtype=torch.float64)
        return [Element(self, canonical_quaternion(row.tolist())) for row in q]

    def element(
        self,
        *,
        matrix: Any = None,
        quaternion: Any = None,
        radians: Any = None,
        degrees: Any = None,
        axis: Any = None,
        **unknown: Any,
    ) -> Element:
        """The rotation given by a 3x3 ``matrix=``, a ``quaternion=(w, x, y, z)``, or an angle
        (``radians=`` / ``degrees=``) about ``axis=`` (a 3-vector, default z: ``Rz``)."""
        kind, value = one_parametrisation(
            self.name,
            ("matrix", "quaternion", "radians", "degrees"),
            dict(matrix=matrix, quaternion=quaternion, radians=radians, degrees=degrees, **unknown),
        )
        if axis is not None and kind not in ("radians", "degrees"):
            raise InvalidArgument(f"SO(3).element(axis=...) goes with radians= or degrees=, not {kind}=")
        if kind == "matrix":
            return Element(self, matrix_to_quaternion(value))
        if kind == "quaternion":
            return Element(self, canonical_quaternion(value))
        theta = check_finite_float(value, kind)
        if kind == "degrees":
            theta = math.radians(theta)
        return Element(self, self._axis_angle_quaternion(theta, (0.0, 0.0, 1.0) if axis is None else axis))

    @staticmethod
    def _axis_angle_quaternion(theta: float, axis: Any) -> Quaternion:
        try:
            ax = [float(a) for a in axis]
        except (TypeError, ValueError) as exc:
            raise InvalidArgument(f"axis must be 3 numbers, got {axis!r}") from exc
        n = math.sqrt(sum(a * a for a in ax)) if len(ax) == 3 else 0.0
        if len(ax) != 3 or not math.isfinite(n) or n < 1e-12:
            raise InvalidArgument(f"axis must be a finite non-zero 3-vector, got {axis!r}")
        s = math.sin(theta / 2) / n
        return canonical_quaternion((math.cos(theta / 2), ax[0] * s, ax[1] * s, ax[2] * s))

    def from_planar(self, g: Element) -> Element:
        """The canonical embedding ``C_N -> SO(2) -> SO(3)``: ``theta -> Rz(theta)``."""
        return self.coerce(g)

    def coverage_kinds(self) -> list[tuple[str, Any]]:
        """A rotation outside the cube's 24: the quarter turns about the axes generate only those."""
        return [("a rotation outside the cube's 24 rotations", lambda g: not on_cube(g.matrix))]

    def special_elements(self) -> list[Element]:
        """The identity and the rotations by 90, 180 and 270 degrees about x, y and z."""
        out = [self.identity()]
        for axis in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)):
            out += [Element(self, self._axis_angle_quaternion(k * math.pi / 2, axis)) for k in (1, 2, 3)]
        return out

    def _from_other(self, g: Element) -> Element | None:
        r = g.radians
        if r is None:
            if g.group.matrix_size == 3 and g.group.embeds_into(self):  # finite subgroups (the cube's rotations)
                return Element(self, matrix_to_quaternion(g.matrix))
            return None
        return Element(self, canonical_quaternion((math.cos(r / 2), 0.0, 0.0, math.sin(r / 2))))

    def embeds_into(self, other: Group) -> bool:
        return other.name in ("SO(3)", "O(3)")

    def _radians(self, g: Element) -> float | None:
        w, x, y, z = g.key
        if abs(x) > AXIS_ATOL or abs(y) > AXIS_ATOL:
            return None
        r = math.fmod(2 * math.atan2(z, w), 2 * math.pi)
        return r + 2 * math.pi if r < 0 else r + 0.0

    def _quaternion(self, g: Element) -> Quaternion:
        return g.key

    def _matrix(self, g: Element) -> torch.Tensor:
        return quaternion_to_matrix(g.key)

    def _label(self, g: Element) -> str:
        angle, axis = _axis_angle(g.key)
        if angle == 0.0:
            return "SO(3) (0°)"
        text = f"{math.degrees(angle):.3g}°" if angle < 1e-3 else format_degrees(angle)
        names = {(1.0, 0.0, 0.0): "x", (0.0, 1.0, 0.0): "y", (0.0, 0.0, 1.0): "z",
                 (-1.0, 0.0, 0.0): "-x", (0.0, -1.0, 0.0): "-y", (0.0, 0.0, -1.0): "-z"}
        rounded = tuple(round(a, 12) + 0.0 for a in axis)
        where = names.get(rounded, "[" + ", ".join(f"{round(a, 3) + 0.0:.3f}" for a in axis) + "]")
        return f"SO(3) ({text} about {where})"

    def _is_identity(self, g: Element) -> bool:
        return _axis_angle(g.key)[0] <= IDENTITY_ATOL


@functools.cache
def SO3() -> SO3Group:
    """The group SO(3) (cached: ``SO3() is SO3()``)."""
    return SO3Group()
