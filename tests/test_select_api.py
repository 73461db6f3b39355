"""``clearance.select`` is ``clearance select`` (issue 32): the same settings, resolved in one place
(``runs/select.py``), give the same typed result, whose JSON is the command's."""

import clearance
from clearance.runs.selection import CandidateResult, SelectionResult
from tests.cli.helpers import run_json

CANDIDATES = [f"candidate-{j}" for j in range(1, 4)]


#: What depends on timing, not on the evidence: the rollouts computed past a decision while the stop
#: signal travels (so the rollouts spent, and the saving), the wall time, where the ledger is.
TIMING = ("wall_seconds", "ledger", "schema_version", "command", "total_rollouts", "saving")


def _strip(d):
    out = {k: v for k, v in d.items() if k not in TIMING}
    out["candidates"] = [{k: v for k, v in c.items() if k != "rollouts_computed"} for c in d["candidates"]]
    return out


def test_the_api_and_the_command_select_the_same_candidate(tmp_path):
    code, cli = run_json("select", *CANDIDATES, "--domain", "calibration", "--conditions", "p0.99", "--max-rollouts",
                         "300", "--workers", "1", "--seed", "2", "--independent-seeds",
                         "--ledger", str(tmp_path / "cli.sqlite"))
    result = clearance.select(CANDIDATES, domain="calibration", conditions="p0.99", max_rollouts=300, workers=1,
                              seed=2, independent_seeds=True, ledger=tmp_path / "api.sqlite")
    assert isinstance(result, SelectionResult) and all(isinstance(c, CandidateResult) for c in result.candidates)
    assert _strip(result.to_json()) == _strip(cli)
    assert result.decision == "approve" and code == 0 and result.chosen in CANDIDATES
    assert result.family_wise_bound <= 0.05
    assert sum(c.rollouts_computed for c in result.candidates) == result.total_rollouts
    assert sum(c.trials for c in result.candidates) <= result.total_rollouts  # computed ⊇ used


def test_the_api_takes_loaded_controllers_beside_sources(tmp_path):
    from clearance.domains import get_domain
    from clearance.policies import load_controller

    mine = load_controller("idle", get_domain("calibration"))
    result = clearance.select([mine, "candidate-2"], domain="calibration", conditions="p0.99", max_rollouts=300,
                              workers=1, ledger=tmp_path / "l.sqlite")
    assert [c.name for c in result.candidates] == ["idle", "candidate-2"]
