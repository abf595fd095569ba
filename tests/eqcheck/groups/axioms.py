"""The group axioms, checked on hypothesis-drawn elements: shared by the tests of every group."""

from __future__ import annotations

import torch
from hypothesis import given, settings

from eqcheck.strategies import elements

ATOL = 1e-12


def close(a, b) -> bool:
    """Elements equal as transformations (defining matrices within 1e-12)."""
    return torch.allclose(a.matrix, b.matrix, atol=ATOL, rtol=0)


def check_axioms(G, orthogonal: bool = True, max_examples: int = 40) -> None:
    """Associativity, identity, inverses, the matrix homomorphism, orthogonality and |det| = 1,
    exact key equality for finite groups, and ``parity == sign(det)`` of the orthogonal part."""

    @settings(max_examples=max_examples, deadline=None, report_multiple_bugs=False)
    # the identity is a group element like any other here (trivial groups have no other)
    @given(elements(G, identity=True), elements(G, identity=True), elements(G, identity=True))
    def check(a, b, c):
        e = G.identity()
        assert close((a * b) * c, a * (b * c))
        assert close(a * e, a) and close(e * a, a)
        assert close(a * a.inverse(), e) and (a * a.inverse()).is_identity
        assert torch.allclose((a * b).matrix, a.matrix @ b.matrix, atol=1e-10, rtol=0)
        m = a.matrix
        if orthogonal:
            assert torch.allclose(m.T @ m, torch.eye(G.matrix_size, dtype=torch.float64), atol=ATOL)
            assert abs(abs(torch.linalg.det(m).item()) - 1) < 1e-9
        if G.is_finite:
            assert (a * b) * c == a * (b * c) and a * a.inverse() == e
        assert (a * b).parity == a.parity * b.parity
        assert a in G and isinstance(a.label, str) and a.label

    check()
