"""`clearance select`: a real selection on the calibration domain equals its simulation, resumes
from its ledger, keeps its family-wise bound, and refuses what it cannot guarantee."""

import pytest

from clearance.domains.calibration import bernoulli_outcomes
from clearance.rollout.seeds import candidate_master_seed
from clearance.rulefile import rule_file_text
from clearance.stats import BayesianRule, optimal_test
from clearance.stats.selection import Allocation, per_candidate_alpha, simulate_selection
from tests.cli.helpers import assert_matches_output_schema, assert_one_line_error, run_cli, run_json

CANDIDATES = [f"candidate-{j}" for j in range(1, 5)]
FAST = ["--domain", "calibration", "--max-rollouts", "300", "--workers", "1"]


def _simulated(p, seed, k=4, independent=True):
    rule = optimal_test(p0=0.95, alpha=per_candidate_alpha(0.05, k), p1=0.99, power=0.8, max_rollouts=300).rule
    streams = {j: bernoulli_outcomes(candidate_master_seed(seed, j) if independent else seed, 300, p)
               for j in range(k)}
    return rule, simulate_selection(Allocation(rule), k, lambda j, a, b: streams[j][a:b])


def test_a_selection_is_its_simulation_and_keeps_the_bound(tmp_path):
    code, d = run_json("select", *CANDIDATES, *FAST, "--conditions", "p0.95", "--independent-seeds", "--seed", "3",
                       "--ledger", str(tmp_path / "s.sqlite"))
    assert_matches_output_schema(d)
    rule, (chosen, evidence, _) = _simulated(0.95, 3)
    assert d["rule"] == rule.describe()
    assert [(c["successes"], c["trials"], c["decision"]) for c in d["candidates"]] == \
        [(e.successes, e.trials, e.decision.value) for e in evidence]
    assert d["chosen"] == (None if chosen is None else CANDIDATES[chosen])
    g = d["guarantee"]
    assert g["family_wise_bound"] <= 0.05 and g["candidates"] == 4 and "Bonferroni" in g["method"]
    assert g["family_wise_bound"] == pytest.approx(4 * g["per_candidate_false_approval_rate"])
    assert code == {"approve": 0, "reject": 1, "continue": 3}[d["decision"]]


def test_goal_first_approves_and_the_text_says_the_bound(tmp_path):
    proc = run_cli("select", *CANDIDATES, *FAST, "--conditions", "p0.99")
    assert proc.returncode == 0, proc.stderr
    out = " ".join(proc.stdout.split())
    assert "APPROVE chosen: candidate-1" in out and "family-wise guarantee" in out and "seeds common" in out


def test_a_selection_resumes_from_its_ledger(tmp_path):
    ledger = str(tmp_path / "s.sqlite")
    code, first = run_json("select", *CANDIDATES, *FAST, "--conditions", "p0.99", "--ledger", ledger, "--budget", "25")
    assert code == 3 and first["budget_exhausted"] and first["total_rollouts"] >= 25
    code, full = run_json("select", *CANDIDATES, *FAST, "--conditions", "p0.99", "--ledger", ledger)
    code_fresh, fresh = run_json("select", *CANDIDATES, *FAST, "--conditions", "p0.99")
    # The resumed selection ends where one run from scratch ends, on the rollouts already in the ledger.
    assert (full["chosen"], full["decision"]) == (fresh["chosen"], fresh["decision"]) and code == code_fresh
    assert [c["trials"] for c in full["candidates"]] == [c["trials"] for c in fresh["candidates"]]
    ids = {c["name"]: c["campaign_id"] for c in first["candidates"] if c["campaign_id"] is not None}
    assert all(c["campaign_id"] == ids[c["name"]] for c in full["candidates"] if c["name"] in ids)


def test_goal_best_continues_until_the_approved_one_is_the_best(tmp_path):
    # Under the uniform prior an unsampled candidate beats a well-evidenced 0.99 with P ≈ 0.016:
    # at threshold 0.6 the first approval is already the best.
    args = ("select", "candidate-1", "candidate-2", *FAST, "--conditions", "p0.99", "--goal", "best")
    code, d = run_json(*args, "--best-threshold", "0.6")
    assert code == 0 and d["chosen"] == "candidate-1" and d["candidates"][1]["trials"] == 0
    assert d["candidates"][0]["probability_best"] >= 0.6
    # At 0.99 it must sample the other too; with common seeds both see the same outcomes, so neither
    # can be the best with 0.99: it goes on until nothing is open, and keeps the lower index.
    code, d = run_json(*args, "--best-threshold", "0.99")
    assert code == 0 and [c["decision"] for c in d["candidates"]] == ["approve", "approve"]
    assert d["chosen"] == "candidate-1" and d["candidates"][0]["probability_best"] == pytest.approx(0.5, abs=1e-9)


def test_refusals(tmp_path):
    assert_one_line_error(run_cli("select", "candidate-1", "candidate-1", *FAST), 2, "distinct names")
    loose = tmp_path / "paper.toml"
    loose.write_text(rule_file_text(BayesianRule()))
    assert_one_line_error(run_cli("select", *CANDIDATES, "--domain", "calibration", "--rule-file", str(loose)), 2,
                          "false-approval rate × 4 candidates ≤ alpha")
    assert_one_line_error(run_cli("select", *CANDIDATES, *FAST, "--rule-file", str(loose)), 2,
                          "either --rule-file or --max-rollouts")
    assert_one_line_error(run_cli("select", str(tmp_path / "none-*.zip")), 2, "a glob that matches")
    empty = tmp_path / "empty"
    empty.mkdir()
    assert_one_line_error(run_cli("select", str(empty)), 2, "a folder of checkpoints")


def test_candidates_from_a_zoo_folder_and_a_glob(tmp_path):
    import json
    import shutil
    from pathlib import Path

    models = Path(__file__).resolve().parents[2] / "models"
    zoo = tmp_path / "zoo"
    zoo.mkdir()
    for d in ("ppo-1M", "ppo-2M"):
        shutil.copytree(models / d, zoo / d)
    (zoo / "manifest.json").write_text(json.dumps({"format": "clearance-zoo", "runs": {}, "controllers": [
        {"name": "PPO-1M", "dir": "ppo-1M", "algo": "ppo", "timesteps": 1},
        {"name": "PPO-2M", "dir": "ppo-2M", "algo": "ppo", "timesteps": 2}]}))
    code, d = run_json("select", str(zoo), "--workers", "1", "--max-rollouts", "200", "--budget", "20")
    assert [c["name"] for c in d["candidates"]] == ["PPO-1M", "PPO-2M"] and d["decision"] == "reject"
    code, g = run_json("select", str(zoo / "ppo-*"), "--workers", "1", "--max-rollouts", "200", "--budget", "20")
    assert len(g["candidates"]) == 2


def test_two_candidates_with_one_identity_are_refused():
    """Campaigns are found again by identity: two candidates with one would share (or swap) one
    campaign on resume, and one controller would count twice in the family-wise bound."""
    from clearance.domains import get_domain
    from clearance.errors import InvalidInputError
    from clearance.policies.base import LoadedController
    from clearance.runs.selection import SelectSettings

    domain = get_domain("calibration")
    same = [LoadedController(object(), name, "ab" * 32, f"src-{name}", "module") for name in ("first", "second")]
    with pytest.raises(InvalidInputError, match="first and second with one identity"):
        SelectSettings(domain=domain, candidates=same, conditions=None, spec=None)
