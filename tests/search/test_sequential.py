"""``estimate --method sis-ce``: sequential importance sampling over the per-step nuisance.

Unbiased on a domain whose failure the per-step draws decide, with a closed-form probability (a
random walk: the Irwin–Hall tail), where it gains what no proposal over ζ can; refused on a domain
that cannot move its nuisance; its rows recorded inside the chain, audited clean, and an edited
proposal, draw or weight caught.
"""

import json
import shutil
import sqlite3

import numpy as np
import pytest

from clearance.errors import InvalidInputError
from clearance.evidence.ledger import Ledger
from clearance.search.estimate import estimate, recompute
from tests.cli.helpers import assert_one_line_error, run_cli, run_json
from tests.evidence.test_tamper import rechain
from tests.search.threshold_domain import ThresholdDomain, settings
from tests.search.walk_domain import WalkDomain, failure_probability

WALK = "tests.search.walk_domain:WalkDomain"


def test_the_estimate_is_unbiased_where_the_per_step_draws_decide():
    p = failure_probability()
    assert p == pytest.approx(8.0305e-4, rel=1e-4)
    runs = [estimate(settings(WalkDomain(), seed=seed), method="sis-ce", target_rse=0.3, budget=3000, stage_size=100)
            for seed in range(8)]
    values = np.array([r.estimate.estimate for r in runs])
    se = np.array([r.estimate.standard_error for r in runs])
    # Seeded Monte Carlo of the estimator: its mean within 3 of its standard errors of the truth, and
    # the 95 % intervals cover the truth about as often as they say.
    assert abs(values.mean() - p) <= 3 * values.std(ddof=1) / np.sqrt(len(values))
    covered = sum(r.estimate.confidence_interval[0] <= p <= r.estimate.confidence_interval[1] for r in runs)
    assert covered >= 6
    plain = (1 - p) / (p * 0.3**2)  # plain sampling needs ~14,000 rollouts for that error
    assert all(r.spent < plain / 10 and r.gain > 10 for r in runs), [(r.spent, r.gain) for r in runs]
    assert np.all(se > 0) and all(r.note() is None for r in runs)


def test_a_proposal_over_the_conditions_cannot_do_what_the_sequential_one_does():
    mc = estimate(settings(WalkDomain(), seed=1), method="is-ce", target_rse=0.25, budget=1200)
    assert mc.estimate.estimate is None or mc.gain < 2  # ζ changes nothing on the walk
    assert "no estimate" in (mc.note() or "") or "gained" in (mc.note() or "")


def test_a_domain_that_cannot_move_its_nuisance_is_refused_before_any_rollout(tmp_path):
    with pytest.raises(InvalidInputError, match="per-step nuisance can be moved"):
        estimate(settings(ThresholdDomain()), method="sis-ce", budget=400)
    proc = run_cli("estimate", "--domain", "cart-pole", "--controller", "random", "--method", "sis-ce",
                   "--budget", "400", "--ledger", str(tmp_path / "e.db"))
    assert_one_line_error(proc, 2, "per-step nuisance can be moved")


@pytest.fixture(scope="module")
def _steered_once(tmp_path_factory):
    """One sis-ce estimate of the walk into a ledger (800 rollouts), run once for the module."""
    path = tmp_path_factory.mktemp("steered") / "walk.db"
    code, out = run_json("estimate", "--domain", WALK, "--controller", "zero", "--method", "sis-ce",
                         "--budget", "800", "--stage-size", "100", "--seed", "4", "--ledger", str(path))
    assert code == 0 and out["method"] == "sis-ce" and out["estimate"] is not None, out
    return path, out


@pytest.fixture
def steered(_steered_once, tmp_path):
    """This test's own copy of the steered ledger, and the estimate that wrote it."""
    made, out = _steered_once
    path = tmp_path / made.name
    shutil.copy2(made, path)
    return path, dict(out)


def rows(path):
    with Ledger(path, create=False, readonly=True) as ledger:
        return list(ledger.rollouts(ledger.campaign(None).id))


def test_steered_rows_carry_their_law_and_weight_and_audit_clean(steered):
    path, out = steered
    recorded = rows(path)
    moved = [r for r in recorded if r.extra["search"].get("drawn_from") == "proposal"]
    kept = [r for r in recorded if r.extra["search"].get("drawn_from") == "G"]
    assert moved and kept and all(r.extra["nuisance"]["moved"] for r in moved)
    assert recompute(recorded).estimate == out["estimate"]  # the number again, from the ledger alone
    code, audit = run_json("audit", str(path), "--all", "--domain", WALK)
    assert code == 0 and audit["clean"], audit


@pytest.mark.parametrize("edit, says", [
    ("tilt", "nuisance"),          # another proposal re-simulates other draws
    ("weight", "log_weight"),      # a weight its nuisance record does not give
    ("sum", "nuisance"),           # a draw's sum edited: the re-simulation hands out the true ones
])
def test_an_edited_proposal_draw_or_weight_is_caught_by_the_audit(steered, edit, says):
    path, _ = steered
    conn = sqlite3.connect(path)
    conn.row_factory = sqlite3.Row
    idx, extra_json = conn.execute("SELECT idx, extra_json FROM rollouts WHERE extra_json LIKE "
                                   "'%\"drawn_from\":\"proposal\"%' ORDER BY idx DESC LIMIT 1").fetchone()
    extra = json.loads(extra_json)
    if edit == "tilt":
        extra["search"]["proposal"]["tilts"][0][1] = 0.0
    elif edit == "weight":
        extra["search"]["log_weight"] += 0.5
    else:
        extra["nuisance"]["bins"][0][3] += 0.25
    with conn:
        conn.execute("UPDATE rollouts SET extra_json = ? WHERE idx = ?",
                     (json.dumps(extra, sort_keys=True, separators=(",", ":")), idx))
        rechain(conn)  # an insider who holds the key: the chain alone cannot tell
    conn.close()
    assert run_cli("ledger", str(path)).returncode == 0
    code, audit = run_json("audit", str(path), "--all", "--domain", WALK)
    assert code == 4 and not audit["clean"]
    assert any(f"row {idx}" in m and says in m for m in audit["mismatches"]), audit["mismatches"]


def test_falsification_that_moves_the_nuisance_finds_what_no_search_over_zeta_can(tmp_path):
    from clearance.search.falsify import falsify

    plain = falsify(settings(WalkDomain(), seed=2), method="random", budget=400)
    assert plain.failures <= 3 and not plain.moved_nuisance  # P(fail) = 8e-4 whatever ζ is
    code, moved = run_json("falsify", "--domain", WALK, "--controller", "zero", "--method", "random", "--budget", "400",
                           "--seed", "2", "--move-nuisance", "--ledger", str(tmp_path / "f.db"))
    assert code == 0 and moved["failures"] >= 60 and moved["moved_nuisance"], moved
    # Each failure found replays with its own draws, and the search audits clean.
    code, audit = run_json("audit", str(tmp_path / "f.db"), "--all", "--domain", WALK)
    assert code == 0 and audit["clean"], audit
    first = moved["modes"][0]["most_likely_member"]
    proc = run_cli("replay", str(tmp_path / "f.db"), "--index", str(first), "--domain", WALK)
    assert proc.returncode == 0 and "matches the ledger" in proc.stdout, proc.stdout + proc.stderr
    with pytest.raises(InvalidInputError, match="--move-nuisance"):
        falsify(settings(ThresholdDomain()), method="random", budget=100, move_nuisance=True)


def test_the_sequential_estimate_refuses_on_the_same_diagnostics():
    # The budget ends while the proposal still adapts: no number, and what was spent said.
    short = estimate(settings(WalkDomain(), seed=5), method="sis-ce", budget=150, stage_size=50)
    assert short.estimate.estimate is None and short.estimate.refusal is not None
    assert short.spent == 150 and "no estimate" in short.note()
    assert "adapting the proposal" in short.spending()
