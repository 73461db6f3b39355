"""Every backend's results are checked in one place before anything is committed (issue 32): a
Ray worker hands back pickled objects the local wire never sees, so the campaign checks what any
backend yields — the shape of a rollout, an index asked for once, the seed its index gives."""

import dataclasses

import pytest

from clearance.campaign import CampaignSettings, run_campaign
from clearance.domains import get_domain, load_conditions
from clearance.errors import RuntimeFailure
from clearance.evidence import Ledger
from clearance.policies import load_controller
from clearance.rollout import LocalBackend
from clearance.stats import BayesianRule


class Tampering:
    """A backend that computes honestly, then changes what it hands back."""

    name, stall_timeout = "tampering", 60.0

    def __init__(self, change):
        self.change = change

    def run(self, task, indices, should_stop):
        honest = list(LocalBackend(1).run(task, indices, should_stop))
        yield from self.change(honest)


def _campaign(tmp_path, backend):
    domain = get_domain("calibration")
    return CampaignSettings(domain=domain, controller=load_controller("idle", domain),
                            conditions=load_conditions(domain, "p0.95"), spec=domain.default_spec(),
                            rule=BayesianRule(min_rollouts=10, max_rollouts=12), fixed=True, backend=backend,
                            ledger=tmp_path / "l.sqlite", allow_no_approval=True)


def _flip(rows):
    return [dataclasses.replace(rows[0], safe=not rows[0].safe), *rows[1:]]


@pytest.mark.parametrize("change, said", [
    (lambda rows: [{"index": 0}, *rows[1:]], "a dict, not a rollout result"),
    (lambda rows: [*rows, dataclasses.replace(rows[0], index=99)], "rollout 99 not asked for"),
    (lambda rows: [*rows, rows[0]], "rollout 0 given twice"),
    (lambda rows: [dataclasses.replace(rows[0], seed=rows[0].seed + 1), *rows[1:]], "on the seed its index gives"),
    (_flip, "safe flag is not all of its constraint flags"),
    (lambda rows: [dataclasses.replace(rows[0], length=-1), *rows[1:]], "index, seed, length or safe flag"),
], ids=["not a result", "unasked index", "twice", "foreign seed", "safe not all flags", "negative length"])
def test_a_backend_that_hands_back_what_was_not_computed_ends_the_run(tmp_path, change, said):
    settings = _campaign(tmp_path, Tampering(change))
    with pytest.raises(RuntimeFailure, match=said):
        run_campaign(settings)
    with Ledger(settings.ledger, create=False) as ledger:
        (campaign,) = ledger.campaigns()
        rows = list(ledger.rollouts(campaign.id))
    assert campaign.status == "failed" and campaign.decision is None
    honest = list(LocalBackend(1).run(_task(settings), range(12), lambda: False))
    by_index = {r.index: r for r in honest}
    assert all(dataclasses.replace(r, wall_seconds=0.0) == dataclasses.replace(by_index[r.index], wall_seconds=0.0)
               for r in rows)  # what was committed before the bad result is what was computed


def _task(settings):
    from clearance.rollout import RolloutTask

    return RolloutTask(settings.domain, settings.controller.controller, settings.conditions, settings.spec,
                       master_seed=settings.master_seed, batch_size=16)


def test_an_honest_backend_of_another_kind_passes_the_same_checks(tmp_path):
    summary = run_campaign(_campaign(tmp_path, Tampering(lambda rows: reversed(rows))))
    assert summary.result.trials == 12
