"""The pieces every HTML page of clearance is built from: one stylesheet, escaping, an embedded
PNG and a table of rows (the validation, search, comparison and study reports share them)."""

from __future__ import annotations

import base64
import html
from typing import Any

CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:2rem auto;max-width:1100px;color:#222}
h1{font-size:1.5rem} h2{font-size:1.15rem;border-bottom:1px solid #ddd;padding-bottom:.2rem;margin-top:2rem}
.banner{padding:1rem 1.4rem;border-radius:8px;color:#fff;font-size:1.3rem;font-weight:600}
.approve{background:#1b7f3b}.reject{background:#b3261e}.continue{background:#9a6b00}
table{border-collapse:collapse;font-size:.9rem} td,th{border:1px solid #ddd;padding:.25rem .6rem;text-align:left}
th{background:#f5f5f5} .grid{display:grid;grid-template-columns:1fr 1fr;gap:1rem} img{max-width:100%}
.note{color:#555;font-size:.9rem} code{background:#f3f3f3;padding:0 .2rem}
.banner code{background:rgba(255,255,255,.22);color:inherit}
"""


def e(value: Any) -> str:
    """Escape anything for HTML text or attribute context."""
    return html.escape(str(value), quote=True)


def png_img(png: bytes, alt: str) -> str:
    return f'<img alt="{e(alt)}" src="data:image/png;base64,{base64.b64encode(png).decode()}">'


def rows_table(rows: list[dict[str, Any]], columns: list[str] | None = None) -> str:
    if not rows:
        return "<p class='note'>none</p>"
    cols = columns or list(rows[0])
    head = "".join(f"<th>{e(c)}</th>" for c in cols)
    body = "".join("<tr>" + "".join(f"<td>{e(fmt(r.get(c)))}</td>" for c in cols) + "</tr>" for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if v is None:
        return "—"
    return str(v)
