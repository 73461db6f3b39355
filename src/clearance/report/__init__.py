"""Figures, tables and the self-contained HTML report (outer layer; matplotlib, Agg)."""
