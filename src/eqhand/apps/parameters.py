r"""The parameter table: per model, model size and component, next to the paper's Table 3.

Components, as Table 3 splits them: **encoder** (EMLP: the C8 steerable CNN; baselines: the CNN
with its MLP head), **reshaper** (EMLP: vector map + 3D projection; baselines: the MLP reshaper),
**decoder**. Three counts per row, in parameters:

* ``stored``: the sizes of the parameter tensors (``sum(p.numel())``).
* ``free``: the dimension the equivariance constraint leaves. escnn's and the vector map's
  parameters are already basis coefficients (free = stored); for the EMLP layers it is read from
  their bases by :func:`eqhand.nn.params.count_parameters` (linear + bilinear). For the baselines
  there is no constraint: free = stored.
* ``comparable``: the figure to set next to Table 3. For the EMLP stages the paper's figures match
  the *free dimension of the linear layers* of the authors' configuration (the bilinear
  coefficients of the gated EMLP layers are not in them; see :mod:`eqhand.nn.params`); for the
  encoder, the vector map and the baselines it is the stored count.

The paper's baselines are counted on the meta device (``torch.device("meta")``): nothing is
allocated. The paper's GNN total (348.02 M) is not the sum of its components (235.73 + 11.73 +
0.56 = 248.02 M); the table shows the paper's printed figure and notes the discrepancy.

Run ``python -m eqhand.apps.parameters`` (the CLI exposes it as ``eqhand params``).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import torch
from torch import nn

from eqhand.baselines import GNNBaseline, MLPBaseline, baseline_config
from eqhand.registry import MODEL_NAMES, SIZE_NAMES, build_model, check_model, check_size

__all__ = ["PAPER_TABLE3", "ParameterRow", "parameter_rows", "format_table", "main"]

#: The paper's Table 3, in millions: {model: (encoder, reshaper, decoder, total)}.
PAPER_TABLE3: dict[str, tuple[float, float, float, float]] = {
    "mlp": (235.73, 11.73, 45.80, 293.26),
    "gnn": (235.73, 11.73, 0.56, 348.02),
    "emlp": (0.06, 1.11, 0.52, 1.69),
}
COMPONENTS = ("encoder", "reshaper", "decoder")


@dataclass(frozen=True)
class ParameterRow:
    """One row: ``model``, ``preset`` (the model size), ``component`` (or ``"total"``) and its counts."""

    model: str
    preset: str
    component: str
    stored: int
    free: int
    comparable: int
    paper_millions: float | None

    def as_dict(self) -> dict:
        return asdict(self)


def _numel(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


def _emlp_counts(stage: nn.Module) -> tuple[int, int, int]:
    """(stored, free, free linear) of an EMLP stage (projection or decoder)."""
    # eqhand.nn imports emlp (jax): only the EMLP rows need it.
    from eqhand.nn.params import count_parameters

    c = count_parameters(stage)
    return c.stored, c.free, c.free_linear


def _component_counts(name: str, preset: str) -> dict[str, tuple[int, int, int]]:
    """{component: (stored, free, comparable)} for one model and size."""
    if name == "emlp":
        model = build_model("emlp", preset)
        enc = _numel(model.encoder)
        vm = _numel(model.vector_map)
        ps, pf, pl = _emlp_counts(model.projection)
        ds, df, dl = _emlp_counts(model.decoder)
        return {"encoder": (enc, enc, enc), "reshaper": (vm + ps, vm + pf, vm + pl), "decoder": (ds, df, dl)}
    config = baseline_config(preset)
    with torch.device("meta"):  # the paper preset has 294 M parameters: count them, allocate none
        if name == "mlp":
            model = MLPBaseline(config)
        else:  # the count does not depend on the topology: a meta Laplacian of the right size
            model = GNNBaseline(config, laplacian=torch.empty(config.out_points, config.out_points))
    return {c: (n, n, n) for c in COMPONENTS for n in [_numel(getattr(model, c))]}


def parameter_rows(models: Sequence[str] = MODEL_NAMES, presets: Sequence[str] = SIZE_NAMES) -> list[ParameterRow]:
    """The table's rows: per model and model size (``presets``), one row per component and a ``total`` row."""
    rows = []
    for name in models:
        check_model(name)
        for preset in presets:
            check_size(preset, name)
            counts = _component_counts(name, preset)
            paper = PAPER_TABLE3[name] if preset == "paper" else (None,) * 4
            for i, comp in enumerate(COMPONENTS):
                rows.append(ParameterRow(name, preset, comp, *counts[comp], paper[i]))
            totals = [sum(counts[c][j] for c in COMPONENTS) for j in range(3)]
            rows.append(ParameterRow(name, preset, "total", *totals, paper[3]))
    return rows


def format_table(rows: Sequence[ParameterRow]) -> str:
    """A plain-text table in millions: stored, free, comparable, the paper's figure and the ratio."""
    head = f"{'model':<6} {'preset':<7} {'component':<10} {'stored M':>10} {'free M':>10} {'comparable M':>13} {'paper M':>9} {'ratio':>7}"
    lines = [head, "-" * len(head)]
    for r in rows:
        paper = f"{r.paper_millions:9.2f}" if r.paper_millions is not None else f"{'':>9}"
        ratio = f"{r.comparable / 1e6 / r.paper_millions:7.3f}" if r.paper_millions else f"{'':>7}"
        lines.append(
            f"{r.model:<6} {r.preset:<7} {r.component:<10} {r.stored / 1e6:10.3f} {r.free / 1e6:10.3f} "
            f"{r.comparable / 1e6:13.3f} {paper} {ratio}"
        )
    lines += [
        "",
        "stored: parameter tensor sizes; free: dimension left by the equivariance constraint (EMLP stages:",
        "linear + bilinear); comparable: the figure Table 3 reports (EMLP stages: free linear dimension).",
        "Paper's GNN total 348.02 M is not the sum of its components (248.02 M).",
    ]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Print the parameter table (``--json`` for machine-readable rows)."""
    parser = argparse.ArgumentParser(prog="eqhand params", description=__doc__.split("\n")[0])
    parser.add_argument("--models", nargs="+", default=list(MODEL_NAMES), choices=MODEL_NAMES)
    parser.add_argument("--sizes", "--presets", dest="presets", nargs="+", default=list(SIZE_NAMES), choices=SIZE_NAMES,
                        help="model sizes (default all)")
    parser.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = parser.parse_args(argv)
    rows = parameter_rows(args.models, args.presets)
    print(json.dumps([r.as_dict() for r in rows], indent=2) if args.json else format_table(rows))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
