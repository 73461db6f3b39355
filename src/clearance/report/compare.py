"""``clearance compare --out compare.html``: campaigns side by side in one self-contained page."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from clearance._format import fmt_prob
from clearance.report import figures
from clearance.report.html_parts import CSS, png_img, rows_table


def compare_html(everything: list[dict[str, Any]]) -> str:
    rows = [r for r in everything if r["evidence"]]
    searches = [{"campaign": f"{r['ledger']}:{r['campaign_id']}", "controller": r["controller"],
                 "search": r["mode"], "method": r["method"], "failures / rollouts": f"{r['failures']} / {r['rollouts']}"}
                for r in everything if not r["evidence"]]
    extra = ("<h2>Search campaigns (not approval evidence)</h2><p class='note'>Their operating conditions were "
             "chosen by a search, not drawn from G: they show where and how the controller fails, and take no part "
             "in the ranking.</p>" + rows_table(searches)) if searches else ""
    if not rows:
        return (f"<!doctype html><html lang='en'><head><meta charset='utf-8'><title>clearance compare</title>"
                f"<style>{CSS}</style></head><body><h1>No validation campaign to compare</h1>{extra}</body></html>")
    table = [{"rank": r["rank"], "controller": r["controller"], "campaign": f"{r['ledger']}:{r['campaign_id']}",
              "decision": r["decision"].upper(), "S / n": f"{r['successes']} / {r['trials']}",
              "posterior mean": r["posterior_mean"],
              "95 % interval": f"[{r['credible_interval'][0]:.4f}, {r['credible_interval'][1]:.4f}]",
              "P(p ≥ p0)": fmt_prob(r["approval_probability"]), "P(best)": fmt_prob(r["probability_best"])}
             for r in rows]
    names = sorted({c for r in rows for c in r["constraint_pass_rates"]})
    posteriors = {f"{r['controller']} (campaign {r['campaign_id']})": (r["posterior_alpha"], r["posterior_beta"])
                  for r in rows}
    passes = [{"controller": f"{r['controller']} ({r['campaign_id']})",
               **{c: r["constraint_pass_rates"].get(c) for c in names}} for r in rows]
    return "\n".join([
        f"<!doctype html><html lang='en'><head><meta charset='utf-8'><title>clearance compare</title>"
        f"<style>{CSS}</style></head><body>",
        f"<h1>{len(rows)} campaigns side by side</h1>",
        "<p class='note'>Ranked by P(p ≥ p0), then P(best) (the posterior probability of the highest capability of "
        "this set), then the posterior mean.</p>",
        rows_table(table), "<h2>Posteriors</h2>", png_img(figures.to_png_bytes(figures.posteriors(posteriors, rows[0]["p0"])),
                                                   "posteriors"),
        "<h2>Per-constraint pass rates</h2>", rows_table(passes, ["controller", *names]), extra, "</body></html>"])


def write_compare(rows: list[dict[str, Any]], out: str | Path) -> Path:
    out = Path(out)
    out.write_text(compare_html(rows), encoding="utf-8")
    return out
