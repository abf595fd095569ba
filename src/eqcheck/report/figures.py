"""The report's figures, drawn with matplotlib (Agg canvas) and embedded as PNG ``data:`` URIs.

Each function takes sections of the results JSON (docs/RESULTS_SCHEMA.md) and returns
:class:`Figure` objects: an id, a title, a caption computed from the data (what the figure shows
and what to read off it), and the PNG as ``data:image/png;base64,...``. No pyplot, no global
backend switch: every figure is a ``matplotlib.figure.Figure`` on its own ``FigureCanvasAgg``,
so drawing a report never touches the caller's matplotlib state.

Text from the results (module names, model names) is drawn literally: ``$`` is escaped so that
matplotlib's mathtext never parses it.
"""

from __future__ import annotations

import base64
import io
import math
from collections import defaultdict
from dataclasses import dataclass
from typing import Any, Iterable

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure as MplFigure

from eqcheck.report.schema import is_finite

__all__ = [
    "Figure",
    "STATUS_COLOURS",
    "model_colour",
    "png_data_uri",
    "curve_figures",
    "blame_figure",
    "lie_figure",
    "training_figure",
]

STATUS_COLOURS = {"passed": "#1a7f37", "failed": "#cf222e", "untested": "#9a6700",
                  "error": "#8250df", None: "#6e7781"}
_MODEL_COLOURS = {"EMLP": "#0969da", "MLP": "#e16f24", "GNN": "#2da44e"}
_CYCLE = ["#8250df", "#bf3989", "#1b7c83", "#953800", "#57606a", "#4d2d8c"]
#: Errors of exactly zero cannot sit on a log axis; they are drawn at this floor (said in captions).
ZERO_FLOOR = 1e-17
_DPI = 100


@dataclass(frozen=True)
class Figure:
    """A finished figure: ``data_uri`` is a self-contained ``data:image/png;base64,...`` string."""

    id: str
    title: str
    caption: str
    alt: str
    data_uri: str


def png_data_uri(png: bytes) -> str:
    """``data:image/png;base64,...`` for PNG bytes."""
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def model_colour(model: str | None, _seen: dict[str, str] = {}) -> str:  # noqa: B006 (memo)
    """A stable colour per model name (EMLP blue, MLP orange, GNN green, others from a cycle)."""
    if model in _MODEL_COLOURS:
        return _MODEL_COLOURS[model]
    key = str(model)
    if key not in _seen:
        _seen[key] = _CYCLE[len(_seen) % len(_CYCLE)]
    return _seen[key]


def _plain(text: Any) -> str:
    """Text drawn literally by matplotlib (``$`` would start mathtext)."""
    return str(text).replace("$", r"\$")


def _short(text: str, n: int = 48) -> str:
    return text if len(text) <= n else text[: n - 1] + "…"


def _new_figure(width: float, height: float) -> MplFigure:
    fig = MplFigure(figsize=(width, height), dpi=_DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _style(ax) -> None:
    ax.spines[["top", "right"]].set_visible(False)
    ax.grid(True, which="major", color="#d0d7de", linewidth=0.6)
    ax.tick_params(labelsize=9)
    ax.set_axisbelow(True)


def _to_uri(fig: MplFigure) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=_DPI, facecolor="white")
    return png_data_uri(buf.getvalue())


def _fmt(x: float) -> str:
    if x == 0:
        return "0"
    return f"{x:.2g}" if 1e-3 <= abs(x) < 1e4 else f"{x:.1e}"


def _floored(values: Iterable[Any]) -> tuple[list[float], bool]:
    out, any_zero = [], False
    for v in values:
        if not is_finite(v):
            out.append(math.nan)
        elif v <= 0:
            out.append(ZERO_FLOOR)
            any_zero = True
        else:
            out.append(float(v))
    return out, any_zero


# -- error versus angle --------------------------------------------------------------------------


def curve_figures(curves: list[dict]) -> list[Figure]:
    """One figure per stage: relative equivariance error against the rotation angle, 0..360 deg.

    Lines: one per curve (model and dtype); float64 dashed. Dotted verticals at multiples of 90
    degrees, where a pixel-grid rotation is an exact permutation.
    """
    by_stage: dict[tuple[str, str | None], list[dict]] = defaultdict(list)
    for c in curves:
        by_stage[(c.get("stage") or "unnamed stage", c.get("inputs") or None)].append(c)
    many_inputs = {stage for (stage, inputs) in by_stage if sum(1 for s, _ in by_stage if s == stage) > 1}
    figures = []
    for k, ((stage, inputs), group) in enumerate(by_stage.items()):
        fig = _new_figure(8.6, 3.5)
        ax = fig.add_subplot()
        _style(ax)
        for a in range(0, 361, 45):
            ax.axvline(a, color="#57606a" if a % 90 == 0 else "#afb8c1",
                       linestyle=":" if a % 90 == 0 else (0, (1, 3)), linewidth=1.0, zorder=0)
        any_zero = False
        best, worst = None, None
        for c in group:
            ys, z = _floored(c["rel_error"])
            any_zero |= z
            label = " ".join(str(x) for x in (c.get("model"), c.get("dtype")) if x) or c.get("name") or "curve"
            ax.plot(c["angles_deg"], ys, color=model_colour(c.get("model")),
                    linestyle="--" if c.get("dtype") == "float64" else "-",
                    linewidth=1.6, marker="o", markersize=2.2, label=_plain(_short(label, 32)))
            for a, e in zip(c["angles_deg"], c["rel_error"]):
                if is_finite(e) and (a % 360) % 90 != 0:
                    if worst is None or e > worst[0]:
                        worst = (e, a, label)
                    if best is None or e < best[0]:
                        best = (e, a, label)
        ax.set_yscale("log")
        ax.set_xlim(0, 360)
        ax.set_xticks(range(0, 361, 45))
        ax.set_xlabel("rotation angle (degrees, counter-clockwise on screen)", fontsize=9)
        ax.set_ylabel("relative error", fontsize=9)
        where = f"{stage} ({_short(inputs, 40)})" if stage in many_inputs and inputs else stage
        ax.set_title(_plain(f"{where}: equivariance error vs angle"), fontsize=10, loc="left")
        ax.legend(fontsize=8, frameon=False, loc="center left", bbox_to_anchor=(1.0, 0.5))
        models = sorted({str(c.get("model")) for c in group if c.get("model")})
        caption = (
            f"Relative equivariance error of the {stage} against the rotation angle, 0 to 360 "
            f"degrees, for {', '.join(models) if models else 'the curves given'} (solid float32, "
            "dashed float64). Dotted lines mark multiples of 90 degrees, where rotating the pixel "
            "grid is an exact permutation and an equivariant network's error falls to rounding."
        )
        if inputs:
            caption += (f" Inputs: {inputs}. Where the input is rendered (sampled) at each angle rather "
                        "than rotated, no interpolation enters between the 90-degree multiples: what is "
                        "left there is the model's own error, so a C8-equivariant model stays low at "
                        "45 degrees and a C4-only one does not.")
        else:
            caption += (" Inputs: not stated by the results (an image rotated by interpolation, as "
                        "before inputs were recorded): between the 90-degree multiples the input "
                        "rotation interpolates, and that error is as large as real breakage.")
        if worst is not None:
            caption += (f" Off the 90-degree multiples the error ranges from {_fmt(best[0])} "
                        f"({best[2]}, {best[1]:g} deg) to {_fmt(worst[0])} ({worst[2]}, "
                        f"{worst[1]:g} deg).")
        if any_zero:
            caption += f" Errors of exactly 0 are drawn at {ZERO_FLOOR:g}."
        figures.append(Figure(id=f"fig-curve-{k}", title=f"Error versus angle: {where}",
                              caption=caption, alt=f"error versus angle plot for {where}",
                              data_uri=_to_uri(fig)))
    return figures


# -- per-layer blame -----------------------------------------------------------------------------


def blame_figure(trace: dict, index: int, *, level: str = "modules") -> Figure:
    """Horizontal bars: each module's relative error, in forward order, coloured by status.

    ``level="stages"``: the trace's top-level modules only (the caller passes them as ``layers``);
    ``"modules"``: the layers as given. Both have the id ``fig-blame-{index}``.
    """
    layers = trace["layers"]
    n = max(len(layers), 1)
    fig = _new_figure(7.2, 1.0 + 0.32 * n)
    ax = fig.add_subplot()
    _style(ax)
    ys = list(range(len(layers)))[::-1]
    vals, any_zero = _floored(layer.get("rel_error") for layer in layers)
    first = trace.get("first_failure")
    local, _ = _floored(layer.get("local_rel_error") for layer in layers)
    colours = [STATUS_COLOURS.get(layer.get("status"), STATUS_COLOURS[None]) for layer in layers]
    finite = [v for v in vals + local if is_finite(v)]
    left = min(finite + [1.0]) / 10
    ax.barh(ys, [v - left if is_finite(v) else 0 for v in vals], left=left, color=colours, height=0.62,
            label="accumulated error (whole run up to this module)")
    has_local = any(is_finite(v) for v in local)
    if has_local:
        ax.scatter(local, ys, marker="D", s=18, color="#1f2328", zorder=3)
    ax.set_xscale("log")
    ax.set_yticks(ys, [_plain(_short(layer["module"])) for layer in layers], fontsize=8)
    for y, layer, v in zip(ys, layers, vals):
        if layer["module"] == first:
            ax.annotate("← first failure", (v, y), xytext=(6, 0), textcoords="offset points",
                        va="center", fontsize=8, color=STATUS_COLOURS["failed"], fontweight="bold")
    ax.set_xlabel("relative equivariance error of the module's output", fontsize=9)
    title = trace.get("name") or f"trace {index + 1}"
    ax.set_title(_plain(_short(title, 90)), fontsize=10, loc="left")
    caption = (
        f"Per-layer blame for {title}"
        + (f" at {trace['element']}" if trace.get("element") and trace["element"] not in title else "")
        + ": bars give the relative equivariance error of each module's output in the whole run "
        "(accumulated up to that module), in forward order (green passed, red failed, amber "
        "untested, purple error). "
    )
    if has_local:
        caption += ("Black diamonds: the module alone on its own recorded input, which tells a module "
                    "that breaks equivariance from one that only carries an earlier error. ")
    caption += (f"The error first exceeds its tolerance in {first}." if first
                else "No module exceeded its tolerance.")
    if any_zero:
        caption += f" Errors of exactly 0 are drawn at {ZERO_FLOOR:g}."
    if level == "stages":
        caption = "Stage level. " + caption
        fid, ftitle = f"fig-blame-{index}", f"Per-stage blame: {title}"
    else:
        fid, ftitle = f"fig-blame-{index}", f"Per-layer blame: {title}"
    return Figure(id=fid, title=ftitle, caption=caption,
                  alt=f"per-layer blame chart for {title}", data_uri=_to_uri(fig))


# -- Lie derivative ------------------------------------------------------------------------------


def lie_figure(lie: list[dict]) -> Figure:
    """Grouped bars: the Lie derivative per layer, one colour per model (log scale).

    When the entries carry ``relative`` (the value over the same norm of the output, unit-free),
    the bars show it, so that models with outputs of different sizes compare; otherwise ``value``.
    """
    relative = any(is_finite(e.get("relative")) for e in lie)
    key = "relative" if relative else "value"
    layers = list(dict.fromkeys(str(e.get("layer") or "model") for e in lie))
    models = list(dict.fromkeys(str(e.get("model") or "model") for e in lie))
    fig = _new_figure(7.2, 3.4)
    ax = fig.add_subplot()
    _style(ax)
    width = 0.8 / max(len(models), 1)
    any_zero = False
    for m, model in enumerate(models):
        xs, vs = [], []
        for e in lie:
            if str(e.get("model") or "model") == model and is_finite(e.get(key)):
                xs.append(layers.index(str(e.get("layer") or "model")) + (m - (len(models) - 1) / 2) * width)
                vs.append(e.get(key))
        vals, z = _floored(vs)
        any_zero |= z
        ax.bar(xs, vals, width=width * 0.92, color=model_colour(model), label=_plain(model))
    ax.set_yscale("log")
    ax.set_xticks(range(len(layers)), [_plain(_short(x, 22)) for x in layers], fontsize=8,
                  rotation=20 if len(layers) > 5 else 0, ha="right" if len(layers) > 5 else "center")
    kinds = sorted({str(e.get("kind")) for e in lie if e.get("kind")})
    ax.set_ylabel(_plain(("relative " if relative else "") + (", ".join(kinds) or "Lie derivative")), fontsize=9)
    ax.set_title("Lie derivative of continuous rotations, per layer", fontsize=10, loc="left")
    ax.legend(fontsize=8, frameon=False)
    caption = (
        "Lie derivative L f = d/dt [rho_out(-t) f(rho_in(t) x)] at t = 0 for continuous SO(2) "
        f"image rotations ({', '.join(kinds) or 'kind not stated'}), per layer and model. Zero for "
        "a perfectly equivariant function; on a pixel grid it measures the aliasing of "
        "interpolation, downsampling and pointwise nonlinearities."
    )
    if relative:
        missing = sum(1 for e in lie if is_finite(e.get("value")) and not is_finite(e.get("relative")))
        caption += (" Bars are relative: the value divided by the same norm of the layer's output "
                    "(unit-free), so models whose outputs differ in size compare."
                    + (f" {missing} entr{'y' if missing == 1 else 'ies'} without a relative value "
                       "are left out of the bars (see the table)." if missing else ""))
    else:
        caption += (" Bars are absolute (the results carry no relative value): they scale with the "
                    "size of each model's output and compare only within one model.")
    if any_zero:
        caption += f" Values of exactly 0 are drawn at {ZERO_FLOOR:g}."
    return Figure(id="fig-lie", title="Lie derivative per layer", caption=caption,
                  alt="Lie derivative bar chart", data_uri=_to_uri(fig))


# -- training curves -----------------------------------------------------------------------------


def training_figure(curves: dict[str, dict[str, list]]) -> Figure:
    """Loss (left) and other per-epoch series (right, e.g. validation mesh error) per model."""
    loss_keys = sorted({k for s in curves.values() for k in s if "loss" in k})
    other_keys = sorted({k for s in curves.values() for k in s if "loss" not in k and k != "epoch"})
    panels = [p for p in (loss_keys, other_keys) if p]
    fig = _new_figure(8.6, 3.4)
    axes = [fig.add_subplot(1, max(len(panels), 1), i + 1) for i in range(max(len(panels), 1))]
    styles = ["-", "--", ":", "-."]
    for ax, keys in zip(axes, panels):
        _style(ax)
        for model, series in curves.items():
            n = max((len(v) for v in series.values()), default=0)
            epochs = series.get("epoch") or list(range(1, n + 1))
            for j, key in enumerate(keys):
                if key in series:
                    ys = [v if is_finite(v) and v > 0 else math.nan for v in series[key]]
                    ax.plot(epochs, ys, color=model_colour(model), linestyle=styles[j % 4],
                            linewidth=1.5, label=_plain(f"{model}: {key}"))
        if all(v > 0 for s in curves.values() for k in keys for v in s.get(k, []) if is_finite(v)):
            ax.set_yscale("log")
        ax.set_xlabel("epoch", fontsize=9)
        ax.legend(fontsize=7, frameon=False)
    axes[0].set_title("Training curves", fontsize=10, loc="left")
    caption = (
        f"Per-epoch training curves for {', '.join(curves)}: "
        + "; ".join(filter(None, [", ".join(loss_keys), ", ".join(other_keys)]))
        + ". Line colour is the model; line style the series."
    )
    return Figure(id="fig-training", title="Training curves", caption=caption,
                  alt="training curves", data_uri=_to_uri(fig))
