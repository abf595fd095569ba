"""Model sizes: each model family's config and the one table of size presets, ``paper`` and ``small``.

A *size* says how big a model is (fields, widths, points); a *schedule* says how it is trained
(:mod:`eqhand.presets`). The two are kept apart: the ``cpu`` schedule trains the ``small`` size.

==========  =================================  ===========================================
family      config                             models (:mod:`eqhand.registry`)
==========  =================================  ===========================================
``emlp``    :class:`EqHandConfig`              ``emlp`` (:class:`eqhand.model.EqHandModel`)
``cnn``     :class:`BaselineConfig`            ``mlp``, ``gnn`` (:mod:`eqhand.baselines`)
==========  =================================  ===========================================

Sizes (:data:`SIZES`): ``paper`` reproduces the paper's Table 3 (the authors' sizes: for the EMLP
8 fields, 256 vectors, EMLP(256 V -> 318 V + 318, 512 V hidden) and a decoder of 318 V + 10 V^2
hidden; for the baselines widths chosen to match Table 3's per-component counts); ``small`` trains
on 2 CPU cores at 64x64.

``config_for(family, size, **overrides)`` is the size's config with ``overrides`` applied through
:func:`replace_fields`, the one "known fields only" override rule (also used by
:class:`eqhand.presets.TrainConfig`). Nothing here imports torch: the CLI reads the names cheaply.

>>> config_for("emlp", "small", vectors=4).vectors
4
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, TypeVar

from eqhand.errors import UsageError

__all__ = ["EqHandConfig", "BaselineConfig", "SIZES", "SIZE_NAMES", "FAMILIES", "config_for",
           "replace_fields", "unknown_name"]

C = TypeVar("C")


@dataclass(frozen=True)
class EqHandConfig:
    """Sizes of :class:`eqhand.model.EqHandModel`; every stage takes its sizes from here alone.

    **Arguments:**

    - ``image_size``: the size the config is meant for (the encoder accepts any ``H = W``
      divisible by ``2**num_blocks``; the latent grid is pooled away by the vector map).
    - ``order``: C_N of the encoder (8). ``encoder_fields``: regular fields per layer (8 = 64
      channels); ``latent_fields``: out of the final convolution; ``num_blocks``, ``kernel_size``;
      ``encoder_pooling``: the encoder's 2x2 downsampling, ``"max"`` (the paper's), ``"average"`` or
      ``"antialiased"`` (:mod:`eqhand.stages.pooling`; all exact at 90 degrees).
    - ``vector_pool``: the vector map's permutation-invariant pooling (``"mean"``, ``"max"``,
      ``"mean+max"``); ``vectors``: the vector map's outputs (``None`` = one per field and pooling).
    - ``projection_points``: k 3D points out of the projection; ``projection_hidden`` (V copies per
      hidden layer), ``projection_layers``.
    - ``decoder_hidden_vectors``, ``decoder_hidden_tensors`` (V and V(x)V copies per hidden layer),
      ``decoder_layers`` (gated blocks before the final linear map); ``out_points`` (954 vertices).
    - ``output_scale_mm``: millimetres per model unit.
    """

    image_size: int = 256
    order: int = 8
    encoder_fields: int = 8
    latent_fields: int = 8
    num_blocks: int = 5
    kernel_size: int = 5
    encoder_pooling: str = "max"
    vector_pool: str = "mean"
    vectors: int | None = 256
    projection_points: int = 318
    projection_hidden: int = 512
    projection_layers: int = 2
    decoder_hidden_vectors: int = 318
    decoder_hidden_tensors: int = 10
    # 2 gated blocks + the final linear map = the paper's "three layers", and the authors' code
    # (EMLP(..., num_layers=2)): its free linear dimension is Table 3's 0.52 M.
    decoder_layers: int = 2
    out_points: int = 954
    output_scale_mm: float = 100.0

    @property
    def vector_count(self) -> int:
        """The vector map's outputs: ``vectors``, or one per latent field and pooling when it is ``None``."""
        return self.vectors if self.vectors is not None else len(self.vector_pool.split("+")) * self.latent_fields


@dataclass(frozen=True)
class BaselineConfig:
    """Sizes of the baselines (both share the encoder and reshaper settings).

    ``image_size`` fixes the encoder's flatten layer. ``encoder_widths`` / ``latent``: the CNN's MLP
    head; ``reshaper_hidden`` / ``reshaper_out``: the reshaper (``reshaper_out`` = 318 points x 3 =
    954, also one feature per vertex for the GNN); ``decoder_hidden``: the MLP decoder;
    ``gnn_hidden`` / ``cheb_k``: the Chebyshev decoder.
    """

    image_size: int = 256
    channels: int = 64
    num_blocks: int = 5
    kernel_size: int = 5
    encoder_widths: tuple[int, ...] = (16384, 8192)
    latent: int = 4096
    reshaper_hidden: tuple[int, ...] = (2322,)
    reshaper_out: int = 954
    decoder_hidden: tuple[int, ...] = (12000,)
    gnn_hidden: tuple[int, ...] = (304, 304, 304)
    cheb_k: int = 3
    out_points: int = 954
    output_scale_mm: float = 100.0


#: The config type of each model family.
FAMILIES: dict[str, type] = {"emlp": EqHandConfig, "cnn": BaselineConfig}

#: The size presets: ``{size: {family: config}}`` (the dataclass defaults are the paper's sizes).
SIZES: dict[str, dict[str, Any]] = {
    "paper": {"emlp": EqHandConfig(), "cnn": BaselineConfig()},
    "small": {
        "emlp": EqHandConfig(image_size=64, encoder_fields=4, latent_fields=8, vectors=None, projection_points=32,
                             projection_hidden=32, decoder_hidden_vectors=32, decoder_hidden_tensors=2),
        "cnn": BaselineConfig(image_size=64, channels=16, encoder_widths=(256,), latent=256, reshaper_hidden=(256,),
                              reshaper_out=954, decoder_hidden=(512,), gnn_hidden=(32, 32)),
    },
}
SIZE_NAMES: tuple[str, ...] = tuple(SIZES)


def unknown_name(kind: str, found: Any, choices: Any, fix: str = "") -> UsageError:
    """The error for a name that is not in ``choices``: ``unknown KIND 'found'; choose one of [...]``."""
    return UsageError(f"unknown {kind} {found!r}; choose one of {list(choices)}" + (f"; {fix}" if fix else ""))


def replace_fields(config: C, overrides: Mapping[str, Any], *, what: str) -> C:
    """A copy of the dataclass ``config`` with ``overrides``; unknown field names are refused.

    JSON round trips (checkpoints) turn tuples into lists: a list given for a tuple field is stored
    as a tuple, so a rebuilt config equals the original.
    """
    fields = {f.name: f for f in dataclasses.fields(config)}  # type: ignore[arg-type]
    bad = sorted(set(overrides) - set(fields))
    if bad:
        raise UsageError(f"unknown {what} settings {bad}; known settings are {sorted(fields)}")
    values = {k: tuple(v) if isinstance(v, list) and isinstance(getattr(config, k), tuple) else v
              for k, v in overrides.items()}
    return dataclasses.replace(config, **values)  # type: ignore[type-var]


def config_for(family: str, size: str = "small", **overrides: Any) -> Any:
    """The ``size`` config of model family ``family`` (``emlp`` or ``cnn``) with ``overrides``."""
    if family not in FAMILIES:
        raise unknown_name("model family", family, sorted(FAMILIES))
    if size not in SIZES:  # the registry's check_size names a schedule given for a size; this is the floor under it
        raise unknown_name("model size", size, SIZE_NAMES,
                           "a size says how big a model is; a training schedule (eqhand.presets) is not one")
    what = "EqHandModel" if family == "emlp" else "baseline"
    return replace_fields(SIZES[size][family], overrides, what=what)
