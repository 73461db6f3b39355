"""Benchmark and study section: the guarantees, measured by repeated campaigns.

1. The calibration domain (rollouts are Bernoulli(p) draws from the seed tree, p exact):
   ``--campaigns`` independent campaigns at each p ∈ {0.90, 0.93, 0.95, 0.97, 0.99} for the
   paper's rule, the Bayesian-designed rule and the optimal table; the observed approval
   frequency with its exact 99 % interval beside the exact OC.
2. ``clearance select`` with k = 10 candidates all at p (``--select-repetitions`` selections
   per p) beside its family-wise bound; and k = 20 at p0 beside "validate each with the
   paper's rule, take the first approve" (the winner's curse).
3. Real controllers near p0 (``--real``): 200 campaigns of the paper's rule each, on
   disjoint seeds (consecutive blocks of one fixed campaign of 20,000 rollouts), the observed
   approval frequency against the OC at the reference capability and at the ends of the
   reference's own 95 % interval.
4. Bayesian calibration: among approved campaigns with q in a bin, the fraction whose true p
   ≥ p0, with p drawn from the rule's own prior U(0, 1) and from U(0.9, 1).

Writes ``study/calibration/README.md`` and its tables (``--out``), prints the rows, and exits
non-zero if an exact value falls outside its 99 % interval or a selection's frequency is
above α beyond its interval.

    .venv/bin/python bench/calibration.py [--campaigns 10000] [--select-repetitions 10000] [--real]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from clearance.stats import BayesianRule, DesignRequirements, design_rule, optimal_test
from clearance.stats.selection import per_candidate_alpha
from clearance.study import calibration as cal
from clearance.study.protocol import reference_counts

P_VALUES = (0.90, 0.93, 0.95, 0.97, 0.99)
REAL = (("tuned-heuristic", "tuned-heuristic"), ("BC-LOWSTD-PPO-1M", "models/bc-lowstd-ppo-1M"))


def select_rule(k: int, horizon: int = 300) -> Any:
    return optimal_test(p0=0.95, alpha=per_candidate_alpha(0.05, k), p1=0.99, power=0.8, max_rollouts=horizon).rule


def _selection(job: tuple[int, float, int]) -> dict[str, Any]:
    k, p, reps = job
    return cal.selection_row(select_rule(k), k, p, reps)


def real_rows(blocks: int = 200) -> list[dict[str, Any]]:
    """The paper's rule on ``blocks`` disjoint 100-rollout blocks of one fixed campaign per controller."""
    import clearance
    from clearance.stats import operating_characteristics

    rule = BayesianRule()
    rows = []
    for name, source in REAL:
        verdict = clearance.validate(source, conditions="paper", fixed=True, max_rollouts=blocks * 100,
                                     min_rollouts=blocks * 100, seed=cal.CALIBRATION_SEED)
        outcomes = [int(r.safe) for r in sorted(verdict.rollouts, key=lambda r: r.index)]
        hits = sum(clearance.run_sequential(rule, outcomes[b * 100:(b + 1) * 100]).decision.value == "approve"
                   for b in range(blocks))
        ref = reference_counts(Path("study/ledger.sqlite"), name) or (verdict.successes, verdict.trials)
        p_ref = ref[0] / ref[1]
        lo, hi = cal.interval(ref[0], ref[1], level=0.95)
        at = operating_characteristics(rule, [p_ref, lo, hi]).approve
        row = cal.frequency_row(f"paper's rule: {name}", p_ref, int(hits), blocks, float(at[0]))
        row.update(reference=f"{ref[0]}/{ref[1]}", reference_interval_95=[lo, hi],
                   exact_at_reference_ends=[float(at[1]), float(at[2])],
                   pooled_capability=verdict.successes / verdict.trials)
        rows.append(row)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaigns", type=int, default=10_000)
    ap.add_argument("--select-repetitions", type=int, default=10_000)
    ap.add_argument("--reliability-campaigns", type=int, default=40_000)
    ap.add_argument("--real", action="store_true", help="also the real controllers (about 5 minutes of rollouts)")
    ap.add_argument("--out", default="study/calibration", help="where the section goes (default study/calibration)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--reliability-only", action="store_true",
                    help="recompute the Bayesian calibration only; the other rows from OUT/calibration.json")
    args = ap.parse_args()
    t0 = time.perf_counter()
    if args.reliability_only:
        kept = json.loads((Path(args.out) / "calibration.json").read_text())
        reliability = reliability_rows_all(args.reliability_campaigns)
        write_section(Path(args.out), kept["approval"], kept["selection"], kept["naive"], reliability, kept["real"],
                      args, kept.get("seconds", 0.0))
        return
    designed = design_rule(DesignRequirements()).design.rule
    rules = {"paper's rule": BayesianRule(), "Bayesian-designed": designed,
             "optimal table (N_max 171)": optimal_test(max_rollouts=171).rule}
    streams = cal.Streams(args.campaigns, max(r.max_rollouts for r in rules.values()))
    rows = cal.approval_rows(rules, P_VALUES, streams)
    jobs = [(10, p, args.select_repetitions) for p in P_VALUES] + [(20, 0.95, args.select_repetitions)]
    with ProcessPoolExecutor(args.workers) as pool:
        select_rows = list(pool.map(_selection, jobs))
    naive = cal.first_of_k_row(BayesianRule(), 20, 0.95, cal.Streams(20 * args.select_repetitions, 100, seed=1),
                               "validate each of 20 (paper's rule), take the first approve")
    reliability = reliability_rows_all(args.reliability_campaigns)
    real = real_rows() if args.real else []
    seconds = time.perf_counter() - t0
    failures = [r for r in rows + real if not r["exact_within_interval"]]
    failures += [r for r in select_rows if r["interval_99_low"] > 0.05 and r["p"] <= 0.95]
    write_section(Path(args.out), rows, select_rows, naive, reliability, real, args, seconds)
    for r in rows + select_rows + [naive] + real:
        print(json.dumps({k: (round(v, 5) if isinstance(v, float) else v) for k, v in r.items()}))
    print(f"{seconds:.0f} s; {len(failures)} rows outside their interval")
    sys.exit(1 if failures else 0)


def reliability_figure(path: Path, reliability: list[dict[str, Any]]) -> None:
    """The reliability diagram: mean q at approval against the fraction with p ≥ p0, per prior."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 4.5))
    for prior in dict.fromkeys(r["prior"] for r in reliability):
        rows = [r for r in reliability if r["prior"] == prior]
        x = [r["mean_q"] for r in rows]
        y = [r["fraction_p_at_least_p0"] for r in rows]
        err = [[yy - r["interval_99_low"] for yy, r in zip(y, rows)], [r["interval_99_high"] - yy for yy, r in zip(y, rows)]]
        ax.errorbar(x, y, yerr=err, marker="o", capsize=3, label=prior)
    ax.plot([0.0, 1.0], [0.0, 1.0], color="gray", ls="--", lw=1, label="calibrated")
    ax.set_xlabel("q (bin mean)")
    ax.set_ylabel("fraction of those campaigns with p ≥ 0.95")
    ax.set_title("Paper's rule: is q calibrated?")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def reliability_rows_all(campaigns: int) -> list[dict[str, Any]]:
    """q at approval (sequential) and q_N of fixed campaigns, under the rule's prior and U(0.9, 1)."""
    rule = BayesianRule()
    return [r for at_approval in (True, False) for prior in ((0.0, 1.0), (0.9, 1.0))
            for r in cal.reliability_rows(rule, prior, campaigns, 0.95, bins=5 if at_approval else 10,
                                          at_approval=at_approval)]


def _table(rows: list[dict[str, Any]], cols: list[str]) -> list[str]:
    def fmt(v: Any) -> str:
        if isinstance(v, float):
            return f"{v:.4f}"
        if isinstance(v, list):
            return "[" + ", ".join(fmt(x) for x in v) + "]"
        return str(v)
    return ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols),
            *("| " + " | ".join(fmt(r.get(c)) for c in cols) + " |" for r in rows)]


def write_section(out: Path, rows: list[dict[str, Any]], select_rows: list[dict[str, Any]], naive: dict[str, Any],
                  reliability: list[dict[str, Any]], real: list[dict[str, Any]], args: argparse.Namespace,
                  seconds: float) -> None:
    out.mkdir(parents=True, exist_ok=True)
    freq = ["rule", "p", "campaigns", "approved", "observed", "interval_99_low", "interval_99_high", "exact",
            "exact_within_interval"]
    lines = ["# The guarantees, measured", "",
             f"Made by `.venv/bin/python bench/calibration.py --campaigns {args.campaigns} --select-repetitions "
             f"{args.select_repetitions}{' --real' if args.real else ''}` ({seconds:.0f} s). Calibration domain: every "
             "rollout a Bernoulli(p) draw from the seed tree, p exact; campaign c has master seed "
             f"{cal.CALIBRATION_SEED} + c. Intervals: exact (Clopper–Pearson) 99 %.", "",
             "## Approval frequency against the exact operating characteristics", "", *_table(rows, freq), "",
             "## Selection: k candidates all at p (`--goal first`, independent seeds, each candidate's rule the "
             "optimal table for α/k on N_max 300)", "",
             *_table(select_rows + [naive], ["rule", "p", "campaigns", "approved", "observed", "interval_99_low",
                                              "interval_99_high", "family_wise_bound", "exact", "mean_rollouts"]),
             "", "The last row is the winner's curse: 20 campaigns of the paper's rule, the first approve taken. Its "
                 "exact value is 1 − (1 − 0.0783)^20.", ""]
    if real:
        lines += ["## Real controllers near p0 (paper's rule, 200 campaigns each on disjoint seeds)", "",
                  *_table(real, freq[:-1] + ["reference", "reference_interval_95", "exact_at_reference_ends",
                                             "pooled_capability", "exact_within_interval"]), "",
                  "`exact` is the OC at the study's reference capability (1,000 rollouts on other seeds); the "
                  "reference's own 95 % interval and the OC at its ends show how much of any gap is the "
                  "reference's uncertainty.", ""]
    lines += ["## Bayesian calibration of q (paper's rule)", "",
              "Each campaign's true p is drawn from the prior named, its rollouts from Bernoulli(p); among the "
              "campaigns that approved with q in a bin (quantile bins: the paper's rule approves as q crosses "
              "τ_A = 0.95, so q at approval sits in [0.950, 0.952]), the fraction whose p ≥ 0.95 — and, for the "
              "whole range of the posterior's claims, q_N of fixed 100-rollout campaigns in ten equal bins. Under "
              "the rule's own prior U(0, 1) the fraction is q (Bayes' theorem; optional stopping does not change "
              "a posterior); under another population of controllers it need not be.", "",
              *_table(reliability, ["prior", "q_low", "q_high", "mean_q", "campaigns_in_bin",
                                    "fraction_p_at_least_p0", "interval_99_low", "interval_99_high"]), ""]
    reliability_figure(out / "reliability.png", reliability)
    lines += ["![reliability diagram](reliability.png)", ""]
    (out / "README.md").write_text("\n".join(lines))
    (out / "calibration.json").write_text(json.dumps({"approval": rows, "selection": select_rows, "naive": naive,
                                                      "real": real, "reliability": reliability, "seconds": seconds},
                                                     indent=1) + "\n")


if __name__ == "__main__":
    main()
