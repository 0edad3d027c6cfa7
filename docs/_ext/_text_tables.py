"""Docutils tables of text nodes, shared by the site's extensions (not an extension itself).

Every cell is a docutils node built from text, never raw HTML, so the HTML writer escapes
whatever a study or a registry put in it.
"""

from __future__ import annotations

from collections.abc import Sequence

from docutils import nodes


def text_table(
    headings: Sequence[str],
    rows: Sequence[Sequence[nodes.Node]],
    widths: Sequence[int],
    *,
    classes: Sequence[str] = (),
    caption: str | None = None,
) -> nodes.table:
    """A table with one heading row of ``headings`` and one row per entry of ``rows``.

    ``widths`` are the columns' relative widths (docutils ``colwidth``).
    """
    table = nodes.table(classes=list(classes))
    if caption is not None:
        table += nodes.title(text=caption)
    group = nodes.tgroup(cols=len(headings))
    table += group
    for width in widths:
        group += nodes.colspec(colwidth=width)
    head = nodes.thead()
    group += head
    head += _row([nodes.Text(heading) for heading in headings])
    body = nodes.tbody()
    group += body
    for cells in rows:
        body += _row(cells)
    return table


def _row(cells: Sequence[nodes.Node]) -> nodes.row:
    row = nodes.row()
    for content in cells:
        entry = nodes.entry()
        entry += nodes.paragraph("", "", content)
        row += entry
    return row
