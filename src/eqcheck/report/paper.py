"""The paper's published numbers, shown beside this project's measurements.

Source: Mitton, Kaul, Murray-Smith, "Rotation Equivariant 3D Hand Mesh Generation from a Single
RGB Image" (the text in ../shared/paper/), on the real-world dataset of Ge et al. (2019),
500 training and 83 validation examples. These are quotations, not measurements.

Each table is described by :class:`PaperTable`: the metric keys that ``training.tables.<key>`` of
the results JSON uses (docs/RESULTS_SCHEMA.md), their headers, and the paper's values per model.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["PaperTable", "PAPER_TABLES", "METRIC_LABELS"]


@dataclass(frozen=True)
class PaperTable:
    """One of the paper's tables: ``values[model][metric]`` (None where the paper has no value)."""

    key: str
    title: str
    caption: str
    metrics: tuple[tuple[str, str], ...]  # (metric key, column header)
    values: dict[str, dict[str, float | None]] = field(default_factory=dict)
    #: Derived columns (numerator key, denominator key, header), computed for this run and the paper.
    ratios: tuple[tuple[str, str, str], ...] = ()


PAPER_TABLES: tuple[PaperTable, ...] = (
    PaperTable(
        key="table1",
        title="Table 1: training loss",
        caption="Training loss split into the vertex loss L_v (mean squared vertex error) and "
        "the Laplacian loss L_l, for the MLP and GNN decoders and the EMLP model.",
        metrics=(("vertex_loss", "vertex loss L_v"), ("laplacian_loss", "Laplacian loss L_l")),
        values={
            "MLP": {"vertex_loss": 1e-6, "laplacian_loss": 1e-6},
            "GNN": {"vertex_loss": 1e-5, "laplacian_loss": 4e-5},
            "EMLP": {"vertex_loss": 5e-6, "laplacian_loss": 3e-6},
        },
    ),
    PaperTable(
        key="table2",
        title="Table 2: mesh error, fixed and rotated orientation",
        caption="Mean vertex error (mm) on the validation set in its fixed orientation and "
        "rotated by 90, 180 and 270 degrees. An equivariant model's two columns agree (ratio "
        "near 1); a model that is not equivariant fails on the rotated set.",
        metrics=(("fixed_mm", "fixed orientation (mm)"), ("rotated_mm", "rotated orientation (mm)")),
        ratios=(("rotated_mm", "fixed_mm", "rotated / fixed"),),
        values={
            "MLP": {"fixed_mm": 5.33, "rotated_mm": 143.10},
            "GNN": {"fixed_mm": 6.02, "rotated_mm": 138.5},
            "EMLP": {"fixed_mm": 9.67, "rotated_mm": 10.41},
        },
    ),
    PaperTable(
        key="table3",
        title="Table 3: trainable parameters (millions)",
        caption="Trainable parameters of each stage, in millions. (The paper's GNN total, "
        "348.02, is not the sum of its parts, 248.02; it is quoted as printed.)",
        metrics=(("encoder", "encoder"), ("reshaper", "reshaper"), ("decoder", "decoder"),
                 ("total", "total")),
        values={
            "MLP": {"encoder": 235.73, "reshaper": 11.73, "decoder": 45.80, "total": 293.26},
            "GNN": {"encoder": 235.73, "reshaper": 11.73, "decoder": 0.56, "total": 348.02},
            "EMLP": {"encoder": 0.06, "reshaper": 1.11, "decoder": 0.52, "total": 1.69},
        },
    ),
)

#: Headers for the metrics a run reports beyond the paper's columns (results JSON keys of
#: ``training.tables``, docs/RESULTS_SCHEMA.md); a key not listed is shown as it is.
METRIC_LABELS: dict[str, str] = {
    "rot45_mm": "all 45° multiples (mm)",
    "fixed_pa_mm": "PA-MPVPE fixed (mm)",
    "rot90_pa_mm": "PA-MPVPE rot90 (mm)",
    "fixed_f5": "F@5 mm fixed",
    "fixed_f15": "F@15 mm fixed",
    "fixed_mpjpe_mm": "MPJPE fixed (mm)",
    "rotated_mpjpe_mm": "MPJPE rotated (mm)",
    "fixed_pa_mpjpe_mm": "PA-MPJPE fixed (mm)",
    "fixed_auc": "3D PCK AUC 20-50 mm, fixed",
    "fixed_orient_deg": "orientation error fixed (°)",
    "epochs": "epochs",
}
