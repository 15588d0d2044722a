"""Pieces of the self-contained HTML reports (the comparative study's and the campaigns'):
number formatting, tables and inline PNG figures. Presentation only."""

from __future__ import annotations

import base64
import html
import io
import math

import numpy as np

__all__ = ["fmt", "table", "png_base64"]


def fmt(v, digits: int = 4) -> str:
    """A table cell's text: ``digits`` significant figures, ``yes``/``no``, ``nan``, ``inf``.

    >>> fmt(3.14159), fmt(True), fmt(float("-inf")), fmt(None)
    ('3.142', 'yes', '-inf', '')
    """
    if v is None:
        return ""
    if isinstance(v, bool | np.bool_):
        return "yes" if v else "no"
    if isinstance(v, float | np.floating):
        v = float(v)
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return f"{v:.{digits}g}"
    return str(v)


def table(headers, rows, left: int = 1) -> str:
    """An HTML table; the first ``left`` columns (and every text cell) align left.

    >>> table(["a", "b"], [["x", 1.5]], left=0)
    "<table><tr><th>a</th><th>b</th></tr><tr><td class='l'>x</td><td>1.5</td></tr></table>"
    """
    th = "".join(
        f"<th class='l'>{html.escape(h)}</th>" if i < left else f"<th>{html.escape(h)}</th>"
        for i, h in enumerate(headers)
    )
    body = []
    for row in rows:
        cells = []
        for i, v in enumerate(row):
            cls = " class='l'" if i < left or isinstance(v, str) else ""
            cells.append(f"<td{cls}>{html.escape(fmt(v))}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><tr>{th}</tr>{''.join(body)}</table>"


def png_base64(fig, dpi: int = 80) -> str:
    """A matplotlib figure as base64 PNG text, for an inline ``data:`` image."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return base64.b64encode(buf.getvalue()).decode("ascii")
