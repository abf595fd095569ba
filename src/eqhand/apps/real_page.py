"""``reports/real/index.html``: the real-photo protocol's page, one self-contained HTML file.

Jinja2 with autoescaping (a target path or model name holding markup is shown as text), pictures as
``data:`` URIs, and a Content-Security-Policy that allows no script and no request (``default-src
'none'; img-src data:``), like eqcheck's report page. The summary table has the id
``summary-table``, every picture is a ``<figure>`` with a ``Figure N.`` caption, so the browser test
checks it the way it checks eqcheck's page.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["render_page"]

_TEMPLATE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="default-src 'none'; img-src data:; style-src 'unsafe-inline'; base-uri 'none'; form-action 'none'">
<link rel="icon" href="data:,">
<title>eqhand real-photo protocol</title>
<style>
body{font-family:system-ui,sans-serif;margin:2em;max-width:1100px;color:#222}
table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:4px 8px;text-align:right}
td:first-child,th:first-child{text-align:left}figure{margin:1.5em 0}figure img{max-width:100%}
figcaption{color:#444;font-size:90%}.note{color:#555;font-size:90%}
</style></head>
<body data-figures="{{ figures|length }}">
<h1>Real-photo protocol</h1>
<p>Target: <code>{{ meta.target }}</code> ({{ meta.kind }}). Models: {{ meta.models|join(", ") }}.
Pre-trained on the synthetic <code>realcrops</code> world, fine-tuned on the 500 training photos (joints only),
evaluated on the 83 validation photos.</p>
<h2>Table 2 in joints</h2>
<table id="summary-table"><thead><tr><th>model</th><th>MPJPE fixed</th><th>rotated 90/180/270</th>
<th>all 45° multiples</th><th>odd 45°</th><th>PA-MPJPE fixed</th><th>AUC 20-50</th>
<th>paper fixed (mesh)</th><th>paper rotated (mesh)</th></tr></thead><tbody>
{% for r in rows %}<tr><td class="cell">{{ r.model }}</td><td class="cell">{{ "%.2f"|format(r.mpjpe_fixed) }}</td>
<td class="cell">{{ "%.2f"|format(r.mpjpe_rotated) }}</td><td class="cell">{{ "%.2f"|format(r.mpjpe_all45) }}</td>
<td class="cell">{{ "%.2f"|format(r.mpjpe_odd45) }}</td><td class="cell">{{ "%.2f"|format(r.pa_mpjpe_fixed) }}</td>
<td class="cell">{{ "%.3f"|format(r.auc_fixed) }}</td><td class="cell">{{ r.paper_mesh_fixed }}</td>
<td class="cell">{{ r.paper_mesh_rotated }}</td></tr>
{% endfor %}</tbody></table>
<p class="note">MPJPE in mm, root-relative, joints regressed from the predicted mesh by the regressor adapted on the
training split. The paper's columns are its mesh errors (MPVPE, 256 px, 1000 epochs, trained on meshes): quoted, and
another metric.</p>
<h2>The 45-degree cost</h2>
<table><thead><tr><th>model</th><th>odd 45° minus fixed</th><th>input interpolation's share</th><th>model's share</th>
</tr></thead><tbody>
{% for r in rows %}<tr><td>{{ r.model }}</td><td>{{ "%.2f"|format(r.mpjpe_odd45 - r.mpjpe_fixed) }}</td>
<td>{{ "%.2f"|format(r.interpolation_share) }}</td><td>{{ "%.2f"|format(r.model_share) }}</td></tr>
{% endfor %}</tbody></table>
<p class="note">Interpolation share: the error on the photos turned by 45 degrees and back (seen upright) minus the
fixed error. Model share: the rest of the 45-degree cost.</p>
{% if hands %}<h2>Handedness</h2>
<p>The left/right classifier on the validation photos (the side the joints tell as truth):
fixed {{ "%.1f"|format(100 * hands.fixed.accuracy) }} %, turned by 90 degrees
{{ "%.1f"|format(100 * hands.rot90.accuracy) }} % of {{ hands.fixed.count }} photos
({{ hands.fixed.left_photos }} left hands).</p>{% endif %}
<h2>Time</h2>
<p>{% for k, v in meta.times_s.items() %}{{ k }} {{ "%.0f"|format(v) }} s{% if not loop.last %}, {% endif %}{% endfor %}
({{ meta.threads }} torch threads; load average at the end {{ meta.load_average|join(", ") }}).</p>
<h2>The validation photos</h2>
{% for f in figures %}<figure id="grid-{{ loop.index }}"><img src="{{ f.uri }}" alt="{{ f.model }} {{ f.view }}">
<figcaption>Figure {{ loop.index }}. {{ f.model }}, {{ "photos as they are" if f.view == "fixed" else "photos turned by 90 degrees" }}:
the predicted mesh and skeleton (coloured by finger) over the true skeleton (white), each tile labelled with its
index and MPJPE.</figcaption></figure>
{% endfor %}
</body></html>
"""


def render_page(rows: Sequence[Mapping[str, Any]], meta: Mapping[str, Any], figures: Sequence[Mapping[str, Any]],
                hands: Mapping[str, Any] | None) -> str:
    """The page's HTML (module docstring)."""
    import jinja2

    env = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined)
    return env.from_string(_TEMPLATE).render(rows=rows, meta=meta, figures=figures, hands=hands)
