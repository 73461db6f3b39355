"""Evidence is bitwise reproducible for neural controllers too (DESIGN, Trust; issue 11 item 5):
rollout i's row is identical with 1 or 2 workers, batch size 1 or 16, and in replay.

24 rollouts a campaign: more than one batch of 16, so that rows finish out of order and slots are
refilled while others run."""

from pathlib import Path

import pytest

from clearance.campaign import CampaignSettings, run_campaign
from clearance.domains import get_domain, load_conditions
from clearance.evidence import Ledger
from clearance.policies import load_controller
from clearance.replay import replay_rollout
from clearance.stats import BayesianRule

REPO = Path(__file__).resolve().parents[1]
PPO = REPO / "models" / "ppo-4M"
ROWS = 24


def rows(path):
    with Ledger(path, create=False, readonly=True) as led:
        return [(r.index, r.seed, r.safe, r.reward, r.length, r.end_reason, r.conditions, r.record, r.flags)
                for r in led.rollouts(led.campaign().id)]


@pytest.fixture(scope="module")
def ledgers(tmp_path_factory):
    if not PPO.exists():
        pytest.skip("the zoo's PPO-4M is not committed")
    tmp = tmp_path_factory.mktemp("bitwise")
    d = get_domain()
    out = {}
    for label, workers, batch in (("w1b16", 1, 16), ("w2b16", 2, 16), ("w1b1", 1, 1)):
        s = CampaignSettings(domain=d, controller=load_controller(str(PPO), d), conditions=load_conditions(d, "paper"),
                             spec=d.default_spec(), rule=BayesianRule(min_rollouts=ROWS, max_rollouts=ROWS),
                             master_seed=5, fixed=True, workers=workers, batch_size=batch, ledger=tmp / f"{label}.sqlite",
                             allow_no_approval=True)
        run_campaign(s)
        out[label] = tmp / f"{label}.sqlite"
    return out


def test_ppo_rows_identical_across_workers_and_batch_sizes(ledgers):
    reference = rows(ledgers["w1b16"])
    assert len(reference) == ROWS
    assert rows(ledgers["w2b16"]) == reference
    assert rows(ledgers["w1b1"]) == reference


@pytest.mark.parametrize("index", [0, 13, ROWS - 1])
def test_replay_of_a_batched_row_matches_bitwise(ledgers, index):
    replay = replay_rollout(ledgers["w2b16"], index, every=1000)
    assert replay.matches, replay.mismatches


@pytest.mark.slow
def test_ppo_rows_on_ray_equal_the_local_ones(ledgers, tmp_path):
    ray = pytest.importorskip("ray")
    from clearance.rollout.ray_backend import RayBackend

    d = get_domain()
    s = CampaignSettings(domain=d, controller=load_controller(str(PPO), d), conditions=load_conditions(d, "paper"),
                         spec=d.default_spec(), rule=BayesianRule(min_rollouts=ROWS, max_rollouts=ROWS), master_seed=5,
                         fixed=True, backend=RayBackend(chunk_size=7, num_cpus=2), ledger=tmp_path / "ray.sqlite",
                         allow_no_approval=True)
    try:
        run_campaign(s)
    finally:
        ray.shutdown()
    assert rows(tmp_path / "ray.sqlite") == rows(ledgers["w1b16"])
