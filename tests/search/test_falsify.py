"""clearance falsify: the search finds what plain sampling misses, reproducibly, and records it as no evidence."""


import numpy as np
import pytest

from clearance.conditions import load_distribution_toml
from clearance.conditions.writer import write_conditions_toml
from clearance.errors import InvalidInputError, LedgerError
from clearance.evidence.ledger import Ledger
from clearance.evidence.matching import find_matching, find_resumable
from clearance.search import FALSIFY_METHODS
from clearance.search.falsify import falsify
from tests.search.threshold_domain import ThresholdDomain, settings

# P(fail) under G: P(a + ε > 0.95) ≈ 0.05.
RARE = ThresholdDomain(limit=0.95)


@pytest.mark.parametrize("method", FALSIFY_METHODS)
def test_every_method_runs_and_the_guided_ones_beat_plain_sampling(method):
    result = falsify(settings(RARE, seed=3), method=method, budget=300)
    assert len(result.results) == 300
    rate = result.failures / 300
    if method in ("thompson", "cma", "cem"):
        assert rate > 3 * 0.05, (method, rate)  # plain sampling: 0.05
    assert all(0 <= r.conditions["a"] <= 1 for r in result.results)


def test_the_default_search_concentrates_failures_and_names_the_mode():
    result = falsify(settings(RARE, seed=1), budget=400)
    assert result.method == "thompson"
    assert result.failures > 0.3 * 400
    top = result.modes[0]
    assert top.constraint == "below"
    assert top.extent["a"][0] > 0.9  # every member of the mode has a above the limit's neighbourhood
    # The most likely member under a uniform G is the least extreme one: nearest G's median.
    members = [r for r in result.results if r.index in top.members]
    centre = [sum((r.conditions[k] - 0.5) ** 2 for k in "abc") for r in members]
    assert next(r for r in members if r.index == top.representative).conditions == members[int(np.argmin(centre))].conditions


def test_a_search_is_reproducible_from_its_seed_and_touches_no_global_rng():
    np.random.seed(123)
    before = np.random.get_state()[1].copy()
    for method in ("thompson", "cma"):
        a = falsify(settings(RARE, seed=9), method=method, budget=120)
        b = falsify(settings(RARE, seed=9), method=method, budget=120)
        assert [(r.conditions, r.record, r.seed) for r in a.results] == [(r.conditions, r.record, r.seed) for r in b.results]
    assert (np.random.get_state()[1] == before).all()


def test_the_nuisance_comes_from_the_seed_tree():
    from clearance.rollout.seeds import rollout_seeds

    result = falsify(settings(RARE, seed=4), method="random", budget=40)
    assert [r.seed for r in result.results] == [rollout_seeds(4, i).env_seed for i in range(40)]


def test_a_budget_that_finds_nothing_is_no_claim_of_safety(tmp_path):
    safe = ThresholdDomain(limit=5.0)  # q ≤ 5 always holds
    result = falsify(settings(safe, ledger=tmp_path / "l.db"), budget=60)
    assert result.failures == 0 and result.modes == [] and result.stress is None


def test_a_search_campaign_is_never_evidence(tmp_path):
    path = tmp_path / "l.db"
    result = falsify(settings(RARE, ledger=path), budget=60)
    with Ledger(path, create=False) as ledger:
        campaign = ledger.campaign(result.campaign_id)
        assert campaign.is_search and campaign.mode == "falsify" and campaign.status == "searched"
        with pytest.raises(LedgerError, match="no approval evidence"):
            campaign.decision_rule()
        with pytest.raises(LedgerError, match="to resume"):
            find_resumable(ledger, {}, result.campaign_id)
        identity = {"domain": campaign.domain, "controller_sha256": campaign.controller["sha256"],
                    "spec_json": campaign.spec, "conditions_json": campaign.conditions, "rule_json": campaign.rule,
                    "mode": campaign.mode, "master_seed": campaign.master_seed}
        assert find_matching(ledger, identity) is None  # the study never builds on it
        rows = list(ledger.rollouts(campaign.id))
        assert [r.extra["search"]["generation"] for r in rows][:3] == [0, 0, 0]


def test_the_emitted_stress_conditions_read_back_exactly_and_validate(tmp_path):
    from clearance.campaign import CampaignSettings, run_campaign
    from clearance.stats import BayesianRule

    result = falsify(settings(RARE, seed=2), method="cem", budget=300)
    out = tmp_path / "stress.toml"
    write_conditions_toml(out, result.stress, "test")
    stress = load_distribution_toml(out)
    assert stress.describe() == result.stress.describe()
    domain = RARE
    rule = BayesianRule(p0=0.9, tau_accept=0.95, tau_reject=0.05, min_rollouts=10, max_rollouts=60)
    base = settings(domain)
    runs = [run_campaign(CampaignSettings(domain=domain, controller=base.controller,
                                          conditions=domain.resolve_conditions(stress), spec=domain.default_spec(),
                                          rule=rule, master_seed=5, workers=w, ledger=tmp_path / f"v{w}.db"))
            for w in (1, 2)]
    # The usual guarantees: rows are a pure function of the index, whatever the worker count.
    rows = [{r.index: (r.conditions, r.record) for r in run.results} for run in runs]
    assert all(rows[1][i] == row for i, row in rows[0].items() if i in rows[1])
    assert runs[0].payload["stopping_time"] == runs[1].payload["stopping_time"]
    rate = sum(not r.safe for r in runs[0].results) / len(runs[0].results)
    assert rate > 0.2  # under G it is 0.05: the stress distribution sits on the failure region
    assert runs[0].decision == "reject"


def test_bad_inputs_are_refused():
    with pytest.raises(InvalidInputError, match="search method"):
        falsify(settings(RARE), method="annealing", budget=10)
    with pytest.raises(InvalidInputError, match="budget"):
        falsify(settings(RARE), budget=1)
    with pytest.raises(InvalidInputError, match="generation size"):
        falsify(settings(RARE), budget=10, population=11)


def test_the_python_api_runs_a_search_on_a_domain_object():
    import clearance

    result = clearance.falsify("zero", domain=RARE, conditions=RARE.presets()["default"], budget=100, workers=1, seed=3)
    assert result.failures > 5 and result.modes
    est = clearance.estimate("zero", domain=RARE, conditions=RARE.presets()["default"], method="mc", budget=400,
                             workers=1)
    assert est.estimate.rollouts == 400 or est.target_reached
