"""The mesh a model predicts, as one value: its faces, topology hash and vertex neighbours.

A :class:`Mesh` is what training, inference and the comparison need to know about the output
topology, and nothing else: ``faces (F, 3)`` int64 (to write and draw meshes), ``topology_hash``
(a checkpoint trained on another topology is refused) and ``neighbours`` (one index list per
vertex, the Laplacian term of the loss). :func:`template_mesh` is the procedural hand's
(:mod:`eqhand.hand.template`); tests build small stand-ins directly.

The identity it keeps: ``template_mesh().topology_hash == template().topology_hash()`` and
``len(template_mesh().neighbours) == template().n_vertices``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from .template import DEFAULT_N_VERTICES, template

__all__ = ["Mesh", "template_mesh"]


@dataclass(frozen=True, eq=False)
class Mesh:
    """``faces (F, 3)`` int64, ``topology_hash`` and ``neighbours`` (``neighbours[i]``: the vertices sharing an edge with ``i``)."""

    faces: torch.Tensor
    topology_hash: str
    neighbours: list[list[int]]

    @property
    def n_vertices(self) -> int:
        """The vertex count (one neighbour list per vertex)."""
        return len(self.neighbours)


def template_mesh(n_vertices: int = DEFAULT_N_VERTICES) -> Mesh:
    """The procedural hand template's :class:`Mesh` (954 vertices by default)."""
    t = template(n_vertices)
    return Mesh(faces=torch.tensor(np.array(t.faces, dtype=np.int64)), topology_hash=str(t.topology_hash()),
                neighbours=[list(map(int, n)) for n in t.neighbours()])
