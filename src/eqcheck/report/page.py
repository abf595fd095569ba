"""The HTML page: results JSON in, one self-contained ``index.html`` out.

``render(results, out_dir)`` validates ``results`` (``eqcheck.results/1``), draws the figures,
renders ``templates/index.html`` with jinja2 (autoescape on, so any text from the results, such
as a module name containing HTML markup, is shown as text) and writes ``out_dir/index.html``
atomically (temporary file in the same folder, then ``os.replace``).

The page needs nothing outside itself: CSS inline, images as ``data:`` URIs, no script, no
external font, and a Content-Security-Policy that forbids every network request. Each section
renders what the results hold and says which keys are absent.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path
from typing import Any

import jinja2

from eqcheck.util.atomic import atomic_write_bytes as _atomic_write_bytes
from eqcheck.report import figures as F
from eqcheck.report.by_test import SHOWN, fmt_angle, group_by_test, sane_angles, shown_status, worst_status
from eqcheck.report import sections as S
from eqcheck.report.paper import METRIC_LABELS, PAPER_TABLES
from eqcheck.report.schema import NONFINITE, is_finite, validate_results

__all__ = ["render", "render_html", "build_context", "atomic_write_text", "atomic_write_bytes", "shown_status",
           "SECTIONS", "EQHAND_SECTIONS"]

#: Machine epsilon (spacing of floats at 1.0) per dtype, for "error in epsilons".
EPS = {"float32": 2.0**-23, "float64": 2.0**-52, "float16": 2.0**-10, "bfloat16": 2.0**-7}


def fmt_num(x: Any, digits: int = 3) -> str:
    """Numbers for tables: ``None`` as an em dash, NaN / inf spelled out, small or large in e-notation."""
    if x is None or isinstance(x, jinja2.Undefined):
        return "—"
    if isinstance(x, str) and x in NONFINITE:
        x = NONFINITE[x]
    if isinstance(x, bool):
        return "yes" if x else "no"
    if not isinstance(x, (int, float)):
        return str(x)
    if isinstance(x, float) and math.isnan(x):
        return "NaN"
    if isinstance(x, float) and math.isinf(x):
        return "∞" if x > 0 else "−∞"
    if x == 0:
        return "0"
    if isinstance(x, int) and abs(x) < 10**6:
        return str(x)
    if 1e-3 <= abs(x) < 1e5:
        return f"{x:.{digits}g}"
    return f"{x:.{max(digits - 1, 1)}e}"


def fmt_paper(x: Any) -> str:
    """The paper's numbers as printed (up to 6 significant digits; tiny ones in e-notation)."""
    if x is None or isinstance(x, jinja2.Undefined):
        return "—"
    if isinstance(x, (int, float)) and x != 0 and not 1e-3 <= abs(x) < 1e5:
        return f"{x:.1e}"
    return f"{x:.6g}" if isinstance(x, (int, float)) else str(x)


def _worst(statuses) -> str | None:
    return worst_status(statuses)


def _css(status: str | None) -> str | None:
    return None if status is None else status.replace(" ", "-")


def _environment(results: dict) -> list[tuple[str, Any]]:
    env = results.get("environment") or {}
    return [(k, v if v is None or isinstance(v, (str, int, float)) else json.dumps(v)) for k, v in env.items()]


def _summary(units: list[dict]) -> dict:
    """Rows (model, stage) x columns (group): the status counts of the tests in each cell (a test
    unit of :func:`~eqcheck.report.by_test.group_by_test` counts once, however many checks or
    hypothesis examples it made)."""
    rows: dict[tuple[str, str], dict[str, Counter]] = {}
    groups: list[str] = []
    for u in units:
        model, stage, group = u["model"], u["stage"], u["group"]
        if group not in groups:
            groups.append(group)
        rows.setdefault((model, stage), {}).setdefault(group, Counter())[u["status"]] += 1
    table = []
    for (model, stage), cells in rows.items():
        row_cells = []
        for g in groups:
            counts = cells.get(g)
            if counts is None:
                row_cells.append(None)
            else:
                row_cells.append({"worst": _css(_worst(counts)),
                                  "counts": [(s, counts[s]) for s in SHOWN if counts[s]]})
        allc = sum(cells.values(), Counter())
        table.append({"model": model, "stage": stage, "cells": row_cells, "worst": _css(_worst(allc))})
    return {"groups": groups, "rows": table}


def _element_rows(check: dict) -> list[dict]:
    eps = EPS.get(check.get("dtype") or "")
    rows = []
    for el in check.get("elements") or []:
        eps_units, derived = el.get("eps_units"), False
        if eps_units is None and eps and is_finite(el.get("rel_max")):
            eps_units, derived = el["rel_max"] / eps, True
        rad = el.get("radians")
        tol = el.get("tolerance") or check.get("tolerance") or {}
        passed = el.get("passed")
        status = el.get("status") or (None if passed is None else ("passed" if passed else "failed"))
        rows.append({
            **el,
            "degrees": math.degrees(rad) if is_finite(rad) else None,
            "label": sane_angles(el.get("label")),
            "eps_units": eps_units,
            "eps_derived": derived,
            "tol": tol,
            "status": status,
            "worst_index": ", ".join(str(i) for i in el.get("worst_index") or []) or None,
        })
    return rows


def _units_by_model(checks: list[dict]) -> list[tuple[str, list[dict]]]:
    """The test units (one per test, model, stage and group) grouped by model, each check with
    its page anchor and element rows."""
    entries = []
    for i, c in enumerate(checks):
        worst = c.get("worst")
        if isinstance(worst, dict):
            worst = {**worst, "label": sane_angles(worst.get("label"))}
        entries.append({**c, "anchor": f"check-{i}", "element_rows": _element_rows(c), "worst": worst})
    grouped: dict[str, list[dict]] = {}
    for j, u in enumerate(group_by_test(entries)):
        u["anchor"] = f"test-{j}"
        grouped.setdefault(u["model"] if u["model"] != "—" else "(no model named)", []).append(u)
    return list(grouped.items())


def _ratio(row: dict, num: str, den: str) -> float | None:
    a, b = row.get(num), row.get(den)
    return a / b if is_finite(a) and is_finite(b) and b != 0 else None


def _training_tables(tables: dict) -> list[dict]:
    """Each paper table beside this run's numbers; tables the paper does not have, as given."""
    out = []
    known = set()
    for pt in PAPER_TABLES:
        known.add(pt.key)
        ours = tables.get(pt.key) or {}
        models = list(dict.fromkeys([*ours, *pt.values]))
        extra = [m for m in dict.fromkeys(k for row in ours.values() for k in row)
                 if m not in dict(pt.metrics)]
        rows = []
        for model in models:
            mine = ours.get(model, {})
            paper = pt.values.get(model, {})
            # (this run, the paper, derived?): the paper's own numbers are shown as printed
            cells = [(mine.get(k), paper.get(k), False) for k, _ in pt.metrics]
            cells += [(_ratio(mine, a, b), _ratio(paper, a, b), True) for a, b, _ in pt.ratios]
            rows.append({"model": model, "cells": cells, "extra": [mine.get(k) for k in extra]})
        out.append({"key": pt.key, "title": pt.title, "caption": pt.caption,
                    "headers": [h for _, h in pt.metrics] + [h for _, _, h in pt.ratios],
                    "extra": [METRIC_LABELS.get(k, k) for k in extra], "rows": rows,
                    "measured": bool(ours)})
    for key, table in tables.items():
        if key in known:
            continue
        metrics = list(dict.fromkeys(k for row in table.values() for k in row))
        out.append({"key": key, "title": str(key), "caption": "Reported by the run (no paper counterpart).",
                    "headers": metrics, "extra": [], "measured": True, "generic": True,
                    "rows": [{"model": m, "cells": [(row.get(k), None, False) for k in metrics], "extra": []}
                             for m, row in table.items()]})
    return out


def _traces(traces: list[dict]) -> list[dict]:
    """Per trace: the stage-level figure and rows, and (when the trace has submodules) every
    module's row, one click away in the template."""
    out = []
    for i, t in enumerate(traces):
        levels = S.stage_levels(t)
        if levels["nested"]:
            stage_layers = [{**st, "module": st["short"]} for st in levels["stages"]]
            failing = next((st["short"] for st in levels["stages"]
                            if st["failure_inside"] or st["module"] == t.get("first_failure")), None)
            fig = F.blame_figure({**t, "layers": stage_layers, "first_failure": failing}, i, level="stages")
        else:
            fig = F.blame_figure(t, i)
        # the submodules are a table one click away (a figure inside a closed <details> would be a
        # figure nobody sees)
        out.append({"trace": t, "fig": fig, "full": levels["nested"], "levels": levels})
    return out


def build_context(results: dict, *, mutants: dict | None = None, bench: dict | None = None,
                  problems: dict[str, str] | None = None) -> dict:
    """Everything the template needs, computed from validated results (and the optional
    ``mutants.json`` / ``bench.json`` records beside them)."""
    checks = results.get("checks") or []
    curves = results.get("curves") or []
    traces = results.get("traces") or []
    lie = results.get("lie") or []
    meshes = results.get("meshes") or []
    training = results.get("training") or {}
    tcurves = training.get("curves") or {}
    ttables = training.get("tables") or {}
    if not (tcurves or ttables):
        training = {}  # e.g. {"tables": {}, "curves": {}} before any training: shown as absent

    curve_figs = F.curve_figures(curves) if curves else []
    lie_fig = F.lie_figure(lie) if lie else None
    trace_views = _traces(traces)
    blame_figs = [v["fig"] for v in trace_views]
    mesh_figs = [
        F.Figure(id=f"fig-mesh-{i}", title=m.get("model") or f"mesh {i + 1}",
                 caption=m.get("caption") or f"Mesh picture for {m.get('model') or 'an unnamed model'} "
                 "(the results gave no caption).",
                 alt=f"mesh picture for {m.get('model') or 'unnamed model'}",
                 data_uri="data:image/png;base64," + m["png_base64"])
        for i, m in enumerate(meshes)
    ]
    train_fig = F.training_figure(tcurves) if tcurves else None

    number = 0
    numbered: dict[str, int] = {}
    # Numbered in page order (the template's section order).
    for fig in [*curve_figs, *blame_figs, *([lie_fig] if lie_fig else []), *mesh_figs,
                *([train_fig] if train_fig else [])]:
        number += 1
        numbered[fig.id] = number

    by_model = _units_by_model(checks)
    units = [u for _, us in by_model for u in us]
    mutation, performance = S.mutation_context(mutants), S.bench_context(bench)
    problems = problems or {}
    precision = [c for u in units for c in u["shown"] if c.get("precision")]
    show, hidden = _sections({
        "curves": bool(curve_figs), "traces": bool(trace_views), "lie": bool(lie), "meshes": bool(mesh_figs),
        "training": bool(training), "mutants": bool(mutation or problems.get("mutants")),
        "bench": bool(performance or problems.get("bench")), "precision": bool(precision)})
    return {
        "schema": results.get("schema"),
        "created": results.get("created"),
        "environment": _environment(results),
        **_tallies(units),
        "n_checks": len(checks),
        "summary": _summary(units),
        "precision": precision,
        "units_by_model": by_model,
        "curve_figs": curve_figs,
        "lie": lie,
        "lie_fig": lie_fig,
        "traces": trace_views,
        "mutants": mutation,
        "bench": performance,
        "problems": problems,
        "mesh_figs": mesh_figs,
        "training": training,
        "train_fig": train_fig,
        "train_tables": _training_tables(ttables) if ttables else [],
        "fig_number": numbered,
        "n_figures": number,
        "show": show,
        "hidden": hidden,
        "has": {k: bool(results.get(k)) for k in ("checks", "curves", "traces", "lie", "meshes", "training")},
    }


#: The page's optional sections in page order: (key, what the hidden-sections line calls it).
SECTIONS = (("curves", "error-versus-angle curves"), ("traces", "per-layer blame"), ("lie", "Lie derivatives"),
            ("meshes", "meshes"), ("training", "training curves and Tables 1–3"), ("mutants", "mutation score"),
            ("bench", "performance"), ("precision", "float32 against float64"))
#: The sections only eqhand's runs fill (its trained models, make mutants, make bench).
EQHAND_SECTIONS = ("meshes", "training", "mutants", "bench")


def _sections(has: dict[str, bool]) -> tuple[dict[str, bool], list[tuple[str, str]]]:
    """Which optional sections the page shows, and the ``(key, name)`` of those it leaves out.

    A section with data is shown. On a report that holds some of eqhand's own data
    (:data:`EQHAND_SECTIONS`) every section is shown, those without data as "Absent", so that a
    missing part of eqhand's run is seen; on any other report (a user's own project) sections
    without data are left out, and named in one line under the summary."""
    eqhand = any(has[k] for k in EQHAND_SECTIONS)
    show = {k: has[k] or eqhand for k, _ in SECTIONS}
    return show, [(k, name) for k, name in SECTIONS if not show[k]]


def _tallies(units: list[dict]) -> dict:
    """The header's counts: tests by status, overall, and per model."""
    totals = Counter(u["status"] for u in units)
    per_model: dict[str, Counter] = {}
    for u in units:
        per_model.setdefault(u["model"] if u["model"] != "—" else "(no model named)", Counter())[u["status"]] += 1
    return {
        "totals": [(s, totals[s]) for s in SHOWN],
        "n_tests": len(units),
        "overall": _css(_worst(totals)) if units else None,
        "models": [{"model": m, "worst": _css(_worst(n)), "counts": [(s, n[s]) for s in SHOWN if n[s]]}
                   for m, n in per_model.items()],
    }


def _environment_jinja() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("eqcheck.report", "templates"),
        autoescape=True,
        # Optional keys of the results are tested with `{% if ... %}`: plain Undefined is falsy.
        undefined=jinja2.Undefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.filters["num"] = fmt_num
    env.filters["paper"] = fmt_paper
    env.filters["angle"] = fmt_angle
    return env


def render_html(results: dict, *, mutants: dict | None = None, bench: dict | None = None,
                problems: dict[str, str] | None = None) -> str:
    """The report page as a string (validates ``results`` first). ``mutants`` / ``bench``: the
    optional ``eqcheck.mutants/1`` and ``eqhand.bench/1`` records (sections absent when None)."""
    validate_results(results)
    template = _environment_jinja().get_template("index.html")
    return template.render(**build_context(results, mutants=mutants, bench=bench, problems=problems))


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that readers see the old file or the new one, never half."""
    _atomic_write_bytes(path, data, fsync=True)


def atomic_write_text(path: str | Path, text: str) -> None:
    """:func:`atomic_write_bytes` of ``text`` encoded as UTF-8."""
    atomic_write_bytes(path, text.encode("utf-8"))


def render(results: dict, out_dir: str | Path) -> Path:
    """Render ``results`` to ``out_dir/index.html`` (created if missing) and return that path.

    ``out_dir/mutants.json`` (``make mutants``) and ``out_dir/bench.json`` (``make bench``), when
    present, add the mutation-score and performance sections; a file that cannot be read is named
    on the page, never fatal.

    Raises :class:`eqcheck.report.ResultsSchemaError` when ``results`` does not follow
    ``eqcheck.results/1``; nothing is written then.
    """
    out_dir = Path(out_dir)
    mutants, mproblem = S.read_optional(out_dir / "mutants.json", "eqcheck.mutants/1")
    bench, bproblem = S.read_optional(out_dir / "bench.json", "eqhand.bench/1")
    problems = {k: v for k, v in (("mutants", mproblem), ("bench", bproblem)) if v}
    html = render_html(results, mutants=mutants, bench=bench, problems=problems)
    if out_dir.exists() and not out_dir.is_dir():
        from eqcheck.errors import InvalidArgument

        raise InvalidArgument(f"out_dir must be a folder, got the file {str(out_dir)!r}; "
                              "pass a folder such as reports/")
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "index.html"
    atomic_write_text(path, html)
    return path
