"""One self-contained HTML page with a study's table and figures."""

from __future__ import annotations

import base64
import html
from pathlib import Path

from .reproduction import Reproduction, format_value


def write_report(reproduction: Reproduction, path: Path, animation: str | None = None) -> Path:
    """Write the report: table, figures inlined as PNG data, a link to the animation.

    Parameters
    ----------
    reproduction : Reproduction
        What :func:`~fbl_pin.studies.reproduce` made.
    path : Path
        The HTML file to write.
    animation : str, optional
        Relative link to the offline meshcat animation.
    """
    notes: list[str] = []
    for r in reproduction.rows:
        if r.why and r.why not in notes:
            notes.append(r.why)
    rows = "\n".join(
        f"<tr><td>{html.escape(r.quantity)}</td><td>{format_value(r.thesis)}</td>"
        f"<td>{format_value(r.thesis_recipe)}</td><td>{format_value(r.ours)}</td>"
        f"<td>{format_value(r.mujoco)}</td><td>{html.escape(r.unit)}</td>"
        f"<td><code>{html.escape(r.measurement)}</code></td>"
        f"<td>{f'[{notes.index(r.why) + 1}]' if r.why else ''}</td></tr>"
        for r in reproduction.rows
    )
    why = "".join(f"<li>{html.escape(note)}</li>" for note in notes)
    images = "\n".join(
        f"<h3>Thesis Fig. {html.escape(key)}</h3>"
        f'<img alt="Fig. {html.escape(key)}" src="data:image/png;base64,'
        f'{base64.b64encode(figure.read_bytes()).decode()}">'
        for key, figure in reproduction.figures.items()
    )
    timings = "".join(
        f"<li>{html.escape(label)}: {seconds:.2f} s</li>"
        for label, seconds in reproduction.timings.items()
    )
    link = (
        f'<p><a href="{html.escape(animation)}">3-D animation of the arm under CTC after the '
        "mass change</a> (offline meshcat page; the ghost arm is the reference).</p>"
        if animation
        else ""
    )
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>fbl_pin: the thesis's two-link studies</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:auto}}
table{{border-collapse:collapse}}td,th{{border:1px solid #bbb;padding:3px 8px}}
td:nth-child(2),td:nth-child(3),td:nth-child(4),td:nth-child(5){{text-align:right}}img{{max-width:100%}}</style></head>
<body><h1>Neuro feedback linearization: the thesis's studies rerun by fbl_pin</h1>
<p>Two-link arm (m1 = 2 kg, m2 = 3 kg, l1 = 1 m, l2 = 1.5 m), quintic 0 → 1 rad in 2 s,
1 ms sampling with zero-order hold, K_p = 100, K_v = 20. Settings:
{html.escape(str(reproduction.settings))}.</p>
<h2>The thesis's numbers and ours</h2>
<table><tr><th>quantity</th><th>thesis</th><th>ours, thesis recipe</th>
<th>ours, library default</th><th>MuJoCo plant</th><th>unit</th><th>measurement</th>
<th>why</th></tr>
{rows}</table>
<h3>Why ours differs (where by more than 20 %)</h3><ol>{why}</ol>
{link}
<p>Beyond the thesis: every controller on mass changes, a UR5 payload and unmodelled
drive dynamics, on both plants: <code>fbl-pin compare --out out/compare</code>
(<a href="../compare/table.md">out/compare/table.md</a>).</p>
<h2>Figures</h2>
{images}
<h2>Run time</h2><ul>{timings}</ul>
</body></html>
"""
    path.write_text(page)
    return path
