"""Linear blend skinning.

A rest vertex ``p`` with weights ``w_j`` (summing to 1) moves to

.. math:: p' = \\sum_j w_j \\, (S_j [p, 1])_{1:3},

where ``S_j = G_j(pose) G_j(rest)^{-1}`` are the skinning transforms of
:func:`eqhand.hand.kinematics.forward_kinematics`. Shapes: ``rest (V, 3)``, ``weights (V, J)``,
``transforms (J, 4, 4)`` -> ``(V, 3)``. Skinning commutes with a global rigid motion applied to all
transforms (``S_j -> M S_j`` gives ``p' -> M p'``) because the weights sum to one.
"""

from __future__ import annotations

import numpy as np


def linear_blend_skinning(rest: np.ndarray, weights: np.ndarray, transforms: np.ndarray) -> np.ndarray:
    """Skin ``rest (V, 3)`` with ``weights (V, J)`` and ``transforms (J, 4, 4)``; returns ``(V, 3)``."""
    rest = np.asarray(rest, dtype=np.float64)
    weights = np.asarray(weights, dtype=np.float64)
    transforms = np.asarray(transforms, dtype=np.float64)
    if rest.ndim != 2 or rest.shape[1] != 3:
        raise ValueError(f"rest vertices must have shape (V, 3), got {rest.shape}")
    if weights.shape[0] != rest.shape[0] or transforms.shape != (weights.shape[1], 4, 4):
        raise ValueError(
            f"weights {weights.shape} and transforms {transforms.shape} do not match rest {rest.shape}: "
            "expected weights (V, J) and transforms (J, 4, 4)"
        )
    blended = np.einsum("vj,jab->vab", weights, transforms[:, :3, :])  # (V, 3, 4)
    return np.einsum("vab,vb->va", blended[:, :, :3], rest) + blended[:, :, 3]
