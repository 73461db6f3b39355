"""A campaign's result is typed (issue 32): ``ValidationResult`` holds the verdict and the evidence,
its JSON is what ``--json`` prints and what the ledger keeps, and it reads back from that JSON."""

import dataclasses

import pytest

from clearance.campaign import CampaignSettings, run_campaign
from clearance.campaign.result import TrajectoryPoint, ValidationResult
from clearance.domains import get_domain, load_conditions
from clearance.evidence import Ledger
from clearance.policies import load_controller
from clearance.stats import BayesianRule


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    domain = get_domain("calibration")
    ledger = tmp_path_factory.mktemp("result") / "l.sqlite"
    settings = CampaignSettings(domain=domain, controller=load_controller("idle", domain),
                                conditions=load_conditions(domain, "p0.97"), spec=domain.default_spec(),
                                rule=BayesianRule(min_rollouts=20, max_rollouts=200), master_seed=3, workers=1,
                                ledger=ledger, fixed=True)
    return run_campaign(settings), ledger


def test_the_result_is_typed_and_its_json_reads_back(campaign):
    summary, _ = campaign
    result = summary.result
    assert isinstance(result, ValidationResult) and result.decision in ("approve", "reject", "continue")
    assert result.trials == 200 == len(result.seeds) == len(result.trajectory)
    assert all(isinstance(t, TrajectoryPoint) for t in result.trajectory)
    assert result.trajectory[-1].approval_probability == result.approval_probability
    assert result.sequential_decision is not None  # fixed N: what the sequential rule would have said
    assert ValidationResult.from_json(result.to_json()) == result
    assert summary.payload == result.to_json() and summary.payload is not summary.payload  # a fresh dict each time


def test_the_ledger_keeps_the_results_json_without_its_trajectory(campaign):
    summary, ledger = campaign
    with Ledger(ledger, create=False) as led:
        stored = led.campaign(summary.result.campaign_id).summary
    expected = summary.result.to_json()
    del expected["trajectory"]
    assert stored == expected
    again = ValidationResult.from_json(stored)
    assert again.trajectory == () and dataclasses.replace(again, trajectory=summary.result.trajectory) == summary.result


def test_optional_parts_appear_in_the_json_only_when_present(campaign):
    result = campaign[0].result
    bare = dataclasses.replace(result, sequential_decision=None, sequential_stopping_time=None, campaign_id=None)
    assert not {"sequential_decision", "campaign_id", "ledger", "calibration"} & set(bare.to_json())
    calibrated = dataclasses.replace(result, calibration={"tau_accept": 0.96})
    assert calibrated.to_json()["calibration"] == {"tau_accept": 0.96}
