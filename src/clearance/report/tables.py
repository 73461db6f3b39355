"""Tables as Markdown, CSV and LaTeX, from a list of rows (dicts with the same keys)."""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any


def _fmt(v: Any) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4f}" if abs(v) < 1000 else f"{v:.0f}"
    return str(v)


def markdown(rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None = None) -> str:
    cols = list(columns or (rows[0].keys() if rows else []))
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    lines += ["| " + " | ".join(_fmt(r.get(c)) for c in cols) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def latex(rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None = None, caption: str = "",
          label: str = "") -> str:
    cols = list(columns or (rows[0].keys() if rows else []))

    def esc(s: str) -> str:
        for a, b in (("\\", r"\textbackslash{}"), ("&", r"\&"), ("%", r"\%"), ("_", r"\_"), ("#", r"\#"),
                     ("$", r"\$"), ("{", r"\{"), ("}", r"\}")):
            s = s.replace(a, b)
        return s

    body = [r"\begin{table}[!t]", r"\centering", r"\begin{tabular}{" + "l" * len(cols) + "}", r"\toprule",
            " & ".join(esc(c) for c in cols) + r" \\", r"\midrule"]
    body += [" & ".join(esc(_fmt(r.get(c))) for c in cols) + r" \\" for r in rows]
    body += [r"\bottomrule", r"\end{tabular}"]
    if caption:
        body.append(r"\caption{" + esc(caption) + "}")
    if label:
        body.append(r"\label{" + label + "}")
    body.append(r"\end{table}")
    return "\n".join(body) + "\n"


def write_table(stem: str | Path, rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None = None,
                caption: str = "", label: str = "") -> list[Path]:
    stem = Path(stem)
    cols = list(columns or (rows[0].keys() if rows else []))
    md, cs, tex = stem.with_suffix(".md"), stem.with_suffix(".csv"), stem.with_suffix(".tex")
    md.write_text((f"**{caption}**\n\n" if caption else "") + markdown(rows, cols))
    with open(cs, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    tex.write_text(latex(rows, cols, caption, label))
    return [md, cs, tex]
