"""Shared fixtures of the equivariance property suites (``pytest -m equivariance``).

Each suite checks one stage of the paper's model (encoder, vector map, 3D projection, decoder) or
the whole model, with hypothesis drawing group elements and inputs and eqcheck measuring both sides
of the identity. Models are tiny (32 px images) and built once per session: the identities are
architectural, so they do not depend on size; the paper-size model is counted, not run, here.
"""

from __future__ import annotations

import pytest
import torch

#: The tiny equivariant model every suite uses (32 px input, 2 regular fields).
TINY = dict(
    image_size=32, encoder_fields=2, latent_fields=4, projection_points=8, projection_hidden=8,
    decoder_hidden_vectors=8, decoder_hidden_tensors=1,
)


@pytest.fixture(scope="session")
def emlp_model():
    from eqhand.registry import build_model

    torch.manual_seed(0)
    return build_model("emlp", "small", **TINY).eval()


@pytest.fixture(scope="session")
def baselines():
    from eqhand.registry import build_model

    torch.manual_seed(0)
    return {name.upper(): build_model(name, "small", image_size=32).eval() for name in ("mlp", "gnn")}


def _smooth_images(n: int, size: int, seed: int) -> torch.Tensor:
    """Band-limited images (a 6x6 random image upsampled bicubically): what a camera sees is
    smooth at the pixel scale; white noise is the worst case for interpolated rotations."""
    g = torch.Generator().manual_seed(seed)
    coarse = torch.rand(n, 3, 6, 6, generator=g)
    return torch.nn.functional.interpolate(coarse, size=(size, size), mode="bicubic", align_corners=True).clamp(0, 1)


@pytest.fixture(scope="session")
def smooth_images():
    """``smooth_images(n, size, seed) -> (n, 3, size, size)`` band-limited images in [0, 1]."""
    return _smooth_images


#: The end-to-end 45-degree suite's model: TINY with 2 residual blocks instead of 5. The identity
#: is architectural; what the block count changes is the latent grid (5 blocks at 32 px leave a
#: 1x1 latent, on which a 45-degree rotation means nothing: measured end-to-end error ~1.0 for
#: the correct model and the mutants alike). 2 blocks at 32-128 px keep an 8x8-32x32 latent.
SHALLOW = dict(TINY, num_blocks=2)


@pytest.fixture(scope="session")
def shallow_emlp():
    from eqhand.registry import build_model

    torch.manual_seed(0)
    return build_model("emlp", "small", **SHALLOW).eval()


def render_hand(size: int, *, seed: int = 0, index: int = 0, supersample: int = 2):
    """``render(g) -> (1, 3, size, size)`` float64: eqhand's procedural hand drawn at the rotated
    pose (:func:`eqhand.data.rendered_turns.turning_hand`: mesh, lights and background turned by
    ``Rz(-theta)`` about the optical axis, then rasterised), so ``render(g)`` is ``g . render(e)``
    exactly at every angle: nothing is interpolated. ``g = None`` is the identity."""
    from eqhand.data.rendered_turns import turning_hand

    return turning_hand(size, index=index, seed=seed, supersample=supersample)


@pytest.fixture(scope="session")
def hand_scene():
    """``hand_scene(size, index=0) -> render(g)`` (see :func:`render_hand`), one renderer per hand and size."""
    made: dict = {}

    def get(size: int, index: int = 0):
        if (size, index) not in made:
            made[size, index] = render_hand(size, index=index)
        return made[size, index]

    return get
