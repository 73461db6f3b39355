"""Benchmark: `clearance select --goal first` on the study's checkpoints against validating every one.

The candidates are the zoo of ``models/`` (its manifest) and the study's built-in baseline,
53 in all. ``select`` runs with its defaults (each candidate judged by the optimal table for
α/k, common seeds, turns of 1, 1, 2, 4, … up to 10) into a fresh ledger; then every
candidate's campaign in that ledger is run on to its decision — the same rule and the same
seeds, the selection's rollouts reused as their prefix — which is what validating every
checkpoint to a decision costs. Prints both totals, their ratio (goal ≤ 25 %), the chosen
checkpoint with its reference capability from the study's ledger (goal ≥ 0.97), and the
family-wise bound (≤ α).

    .venv/bin/python bench/selection.py [--zoo models] [--workers 2]
"""

from __future__ import annotations

# Named selection.py, not select.py: a bench/select.py shadows the standard library's `select`
# for every other script in bench/ (socket, selectors and subprocess import it).
import argparse
import json
import tempfile
import time
from pathlib import Path

from clearance.domains import get_domain, load_conditions
from clearance.policies import load_controller
from clearance.runs.selection import SelectSettings, every_to_a_decision, run_selection
from clearance.study.protocol import reference_counts


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--zoo", default="models")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--baseline", default="tuned-heuristic")
    args = ap.parse_args()
    from clearance.runs.select import expand_candidates

    domain = get_domain()
    candidates = expand_candidates([args.zoo], domain) + [load_controller(args.baseline, domain)]
    with tempfile.TemporaryDirectory() as tmp:
        ledger = Path(tmp) / "select.sqlite"
        settings = SelectSettings(candidates=candidates, domain=domain, conditions=load_conditions(domain, "paper"),
                                  spec=domain.default_spec(), ledger=ledger, workers=args.workers)
        t0 = time.perf_counter()
        result = run_selection(settings)
        t_select = time.perf_counter() - t0
        t0 = time.perf_counter()
        every = every_to_a_decision(settings)
        t_all = time.perf_counter() - t0
    chosen = result.chosen
    ref = reference_counts(Path("study/ledger.sqlite"), chosen) if chosen else None
    ratio = result.total_rollouts / every
    print(json.dumps({"candidates": len(candidates), "chosen": chosen,
                      "chosen_reference": None if ref is None else f"{ref[0]}/{ref[1]}",
                      "select_rollouts": result.total_rollouts, "every_to_a_decision": every,
                      "ratio": round(ratio, 4), "family_wise_bound": result.family_wise_bound,
                      "select_seconds": round(t_select, 1), "every_seconds": round(t_all, 1)}, indent=1))
    ok = ratio <= 0.25 and ref is not None and ref[0] / ref[1] >= 0.97 and result.family_wise_bound <= 0.05
    print(f"goal (≤ 25 % of the rollouts, chosen reference ≥ 0.97, bound ≤ α): {'met' if ok else 'NOT met'}")


if __name__ == "__main__":
    main()
