"""What a checkpoint's model config is built into, and the mesh it predicts: one :class:`Blueprint`.

Training, inference and the comparison each need the same two things besides the checkpoint: a
``build(model_config) -> nn.Module`` (the registry's :func:`build_model_from_config` by default)
and the output :class:`eqhand.hand.mesh.Mesh` (the hand template's by default). They take one
``blueprint=`` instead of four loose arguments; ``None`` means :func:`default_blueprint`, looked
up when it is needed (:func:`resolve`), so a test replaces it in one place.

The identity it keeps: a model built by ``blueprint.build(config)`` maps ``(B, 3, H, H)`` images
to ``(B, blueprint.mesh.n_vertices, 3)`` meshes whose faces are ``blueprint.mesh.faces``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from torch import nn

from eqhand.hand.mesh import Mesh, template_mesh
from eqhand.registry import build_model

__all__ = ["Blueprint", "ModelFn", "build_model_from_config", "default_blueprint", "resolve"]

ModelFn = Callable[[Mapping[str, Any]], nn.Module]


def build_model_from_config(model_config: Mapping[str, Any]) -> nn.Module:
    """``eqhand.registry.build_model(name, size, **overrides)`` (the size is stored as ``"preset"``)."""
    return build_model(model_config["name"], model_config["preset"], **dict(model_config.get("overrides", {})))


@dataclass(frozen=True)
class Blueprint:
    """``build``: model config -> module; ``mesh``: the topology its output has."""

    build: ModelFn
    mesh: Mesh


def default_blueprint() -> Blueprint:
    """The registry's models on the procedural hand template."""
    return Blueprint(build=build_model_from_config, mesh=template_mesh())


def resolve(blueprint: Blueprint | None) -> Blueprint:
    """``blueprint``, or :func:`default_blueprint` (looked up at call time) when it is ``None``."""
    return default_blueprint() if blueprint is None else blueprint
