"""Probabilities for people: the one formatter of the CLI, the report and the CI summary."""

from __future__ import annotations


def fmt_prob(x: float, complement: float | None = None) -> str:
    """A probability for people: tiny values in scientific notation, values near 1 as 1 − ε.

    ``complement`` is 1 − x computed directly (e.g. the risk beside q): near 1, x itself has
    lost the digits that matter.
    """
    if x == 0.0:
        return "0"
    if x < 1e-4:
        return f"{x:.4g}"
    eps = complement if complement is not None else 1.0 - x
    if eps < 1e-4:
        if eps > 0:
            return f"1 − {eps:.3g}"
        return "1" if x == 1.0 and complement is None else "1 − <1e-300"
    return f"{x:.4f}"


def escape_terminal(text: object) -> str:
    """User text (a path, a name, a message quoting them) safe to print on a terminal: control
    characters (ESC, CR, BEL, backspace …) are shown as ``\\xNN`` escapes, so a ledger path or a
    conditions name cannot move the cursor, recolour or overwrite what clearance printed."""
    return "".join(ch if ch.isprintable() or ch in "\t" else ascii(ch)[1:-1] for ch in str(text))
