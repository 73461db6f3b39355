"""Built-ins declare their identities (law, version, gains, arguments) instead of hashing their
source (issue 32): a law can be refactored without becoming another controller, a gain cannot
change without becoming one, and ledgers recorded before still resume and audit clean."""

import functools
import shutil
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from clearance.audit import audit_ledger
from clearance.cli import main
from clearance.domains import get_domain
from clearance.domains.gym_env import GymDomain
from clearance.domains.lunar_lander.heuristics import HeuristicController, TunedHeuristicController
from clearance.domains.random_action import RandomAction
from clearance.policies.builtin_identity import builtin_identity, declaration, recorded_as, source_identity
from clearance.policies.loader import load_controller_here
from clearance.policies.recorded_identities import RECORDED_AS

BEFORE = Path(__file__).resolve().parents[1] / "fixtures" / "ledgers" / "before_declared_identities.sqlite"
BUILT_IN = ("lunar-lander", "lunar-lander-discrete", "cart-pole", "calibration")


@pytest.fixture
def before(tmp_path, monkeypatch):
    """A copy of the fixture ledger, with the (non-secret) key it was written with, mode 0600."""
    path, key = tmp_path / "before.sqlite", tmp_path / "fixture.key"
    shutil.copy(BEFORE, path)
    shutil.copy(BEFORE.with_name("fixture.key"), key)
    key.chmod(0o600)
    monkeypatch.setenv("CLEARANCE_KEY_FILE", str(key))
    return path


def _campaigns(path):
    with sqlite3.connect(path) as conn:
        return conn.execute("SELECT id, domain, controller_name, controller_sha256 FROM campaigns ORDER BY id").fetchall()


def test_the_fixture_was_recorded_under_source_digests_that_are_not_todays_identities(before):
    """The fixture holds what an older clearance wrote: no campaign's digest is a declared identity."""
    rows = _campaigns(before)
    assert {d for _, d, _, _ in rows} == {*BUILT_IN, "gym:CartPole-v1", "gym:Pendulum-v1"}
    declared = {builtin_identity(f) for name in BUILT_IN for f in get_domain(name).builtin_controllers().values()}
    assert not declared & {sha for *_, sha in rows}


def test_every_ledger_recorded_before_declared_identities_audits_clean(before):
    for campaign_id, domain, name, _ in _campaigns(before):
        result = audit_ledger(before, campaign_id=campaign_id, sample=None, workers=1)
        assert result.clean, (domain, name, result.mismatches)
        assert len(result.checked) == 6


def test_a_campaign_recorded_before_resumes_under_the_declared_identity(before, capsys):
    args = ["validate", "--domain", "lunar-lander", "--controller", "heuristic", "--max-rollouts", "6",
            "--min-rollouts", "6", "--allow-no-approval", "--ledger", str(before), "--seed", "5", "--json"]
    assert main([*args, "--resume", "--campaign", "1"]) == 1
    assert '"campaign_id": 1' in capsys.readouterr().out
    assert len(_campaigns(before)) == 7  # found and finished, not a new campaign


@pytest.mark.parametrize("name", BUILT_IN)
def test_every_built_in_of_the_built_in_domains_declares_its_identity_and_maps_to_what_it_was(name):
    for controller, factory in get_domain(name).builtin_controllers().items():
        assert declaration(factory) is not None, controller
        assert len(recorded_as(factory)) >= 1, controller
        loaded = load_controller_here(controller, get_domain(name))
        assert loaded.sha256 == builtin_identity(factory) and loaded.recorded_as == recorded_as(factory)


def test_the_table_maps_each_declared_identity_to_one_source_digest():
    assert all(len(old) == 1 for old in RECORDED_AS.values())
    assert len({old for (old,) in RECORDED_AS.values()}) == len(RECORDED_AS)


def test_a_refactored_law_keeps_its_identity_and_a_changed_gain_or_version_does_not():
    moved = type("Moved", (), {"__module__": "clearance.domains.elsewhere", "LAW": HeuristicController.LAW,
                               "LAW_VERSION": 1, "GAINS": dict(HeuristicController.GAINS)})
    assert builtin_identity(moved) == builtin_identity(HeuristicController)
    assert builtin_identity(TunedHeuristicController) != builtin_identity(HeuristicController)
    raised = type("Raised", (HeuristicController,), {"LAW_VERSION": 2})
    assert builtin_identity(raised) != builtin_identity(HeuristicController) and recorded_as(raised) == ()
    nudged = type("Nudged", (HeuristicController,), {"GAINS": {**HeuristicController.GAINS, "kv": 0.5000001}})
    assert builtin_identity(nudged) != builtin_identity(HeuristicController)


def test_a_plug_in_that_declares_a_law_is_still_identified_by_its_code():
    """Only clearance's own built-ins are trusted to declare: a plug-in's law is the user's code."""
    theirs = type("Theirs", (), {"__module__": "their_package.controllers", "LAW": HeuristicController.LAW,
                                 "LAW_VERSION": 1, "GAINS": dict(HeuristicController.GAINS)})
    assert declaration(theirs) is None
    assert builtin_identity(theirs) == source_identity(theirs) != builtin_identity(HeuristicController)


def test_the_random_action_of_every_gym_domain_maps_to_its_digest_before_the_move():
    """Its old identity was its factory's repr (space and bounds), under the class's old module."""
    import hashlib

    factory = GymDomain("Pendulum-v1").builtin_controllers()["random"]
    old = "functools.partial(<class 'clearance.domains.gym_env.RandomAction'>, ActionSpace(kind='box', n=0, dim=1), " \
          "array([-2.]), array([2.]))"
    assert recorded_as(factory) == (hashlib.sha256(old.encode()).hexdigest(),)
    assert recorded_as(functools.partial(RandomAction, factory.args[0])) == ()


def test_one_random_action_gives_the_lander_the_draws_it_always_had():
    """The continuous lander's random was g.uniform(-1, 1, size=2) per row; RandomAction's
    uniform between the bounds gives the same bits from the same generators."""
    lander = get_domain("lunar-lander").builtin_controllers()["random"]()
    seeds = [np.random.default_rng(s) for s in range(5)]
    before = np.stack([np.random.default_rng(s).uniform(-1.0, 1.0, size=2) for s in range(5)])
    assert np.array_equal(lander.act(np.zeros((5, 8)), seeds), before)
    discrete = get_domain("lunar-lander-discrete").builtin_controllers()["random"]()
    assert discrete.act(np.zeros((3, 8)), [np.random.default_rng(s) for s in range(3)]).tolist() == [
        [float(np.random.default_rng(s).integers(0, 4))] for s in range(3)]
