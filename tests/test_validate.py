import os
import signal
import sqlite3
import subprocess
import time

import pytest

from clearance.campaign import CampaignSettings, run_campaign
from clearance.domains import get_domain, load_conditions
from clearance.errors import LedgerError, RuntimeFailure
from clearance.evidence import Ledger
from clearance.policies import load_controller
from clearance.stats import BayesianRule
from tests.cli.helpers import CLEARANCE, assert_decided
from tests.fakes import FakeDomain, FaultPlan, env_seed_of

SMALL = BayesianRule(min_rollouts=10, max_rollouts=40)


def settings(**kw):
    d = get_domain()
    base = dict(domain=d, controller=load_controller("tuned-heuristic", d), conditions=load_conditions(d, "paper"),
                spec=d.default_spec(), rule=SMALL, master_seed=1, workers=1, allow_no_approval=True)
    base.update(kw)
    return CampaignSettings(**base)


def calibration_settings(**kw):
    """A campaign whose rollouts are instant Bernoulli draws (p = 0.99): for what is about the
    campaign's bookkeeping (resume, rules, the ledger), not about simulating a lander."""
    d = get_domain("calibration")
    return settings(domain=d, controller=load_controller("candidate-1", d), conditions=load_conditions(d, "p0.99"),
                    spec=d.default_spec(), **kw)


def fake_settings(plan=None, **kw):
    d = FakeDomain(plan)
    base = dict(domain=d, controller=load_controller("zero", d), conditions=load_conditions(d, "default"),
                spec=d.default_spec(), rule=BayesianRule(p0=0.5, min_rollouts=5, max_rollouts=30), master_seed=4,
                workers=1)
    base.update(kw)
    return CampaignSettings(**base)


def rows(path, cid=1):
    with Ledger(path, create=False, readonly=True) as led:
        return [(r.index, r.seed, r.safe, r.reward, r.length, r.end_reason, r.conditions, r.record)
                for r in led.rollouts(cid)]


def test_fixed_and_sequential_agree_on_the_stopping_time(tmp_path):
    fixed = run_campaign(settings(fixed=True, ledger=tmp_path / "a.sqlite")).payload
    seq = run_campaign(settings(ledger=tmp_path / "b.sqlite")).payload
    assert fixed["trials"] == 40 and fixed["rollouts_computed"] == 40
    assert fixed["sequential_decision"] == seq["decision"]
    assert fixed["sequential_stopping_time"] == seq["stopping_time"]
    # The sequential campaign's evidence is the prefix of the fixed one's.
    assert rows(tmp_path / "b.sqlite")[: seq["stopping_time"]] == rows(tmp_path / "a.sqlite")[: seq["stopping_time"]]
    for key in ("decision", "stopping_time", "trials", "successes", "failures", "approval_probability",
                "false_approval_risk", "posterior_alpha", "posterior_beta", "constraint_pass_rates",
                "end_reasons", "mean_reward", "rollouts_computed", "steps", "wall_seconds", "campaign_id", "ledger"):
        assert key in seq


def test_same_seed_same_evidence_one_or_two_workers(tmp_path):
    a = run_campaign(settings(fixed=True, ledger=tmp_path / "1.sqlite", workers=1)).payload
    b = run_campaign(settings(fixed=True, ledger=tmp_path / "2.sqlite", workers=2)).payload
    assert rows(tmp_path / "1.sqlite") == rows(tmp_path / "2.sqlite")
    assert a["successes"] == b["successes"]


def test_sequential_stops_at_first_decision_and_ignores_later_rollouts(tmp_path):
    # Fake domain where everything is unsafe: reject at N_min = 5, whatever else finished.
    plan = FaultPlan(crash_at={env_seed_of(4, i): 1 for i in range(30)})
    p = run_campaign(fake_settings(plan, workers=2, ledger=tmp_path / "f.sqlite")).payload
    assert p["decision"] == "reject" and p["stopping_time"] == 5 and p["trials"] == 5
    assert p["rollouts_computed"] >= 5


def test_errors_count_unsafe_or_abort(tmp_path):
    plan = FaultPlan(raise_at={env_seed_of(4, 2): 1})
    p = run_campaign(fake_settings(plan, fixed=True)).payload
    assert p["end_reasons"].get("error") == 1 and p["errored_rollouts"] == 1
    with pytest.raises(RuntimeFailure, match="no decision was made"):
        run_campaign(fake_settings(plan, fixed=True, on_error="abort", ledger=tmp_path / "ab.sqlite"))
    with Ledger(tmp_path / "ab.sqlite", create=False) as led:
        assert led.campaign().status == "aborted" and led.campaign().decision is None


def test_resume_refuses_a_different_rule(tmp_path):
    path = tmp_path / "r.sqlite"
    run_campaign(calibration_settings(ledger=path))
    with pytest.raises(LedgerError, match="expected the same decision rule"):
        run_campaign(calibration_settings(ledger=path, resume=True, rule=BayesianRule(p0=0.9, min_rollouts=10, max_rollouts=40)))
    with pytest.raises(LedgerError, match="expected the same decision rule"):  # a shorter N_max is another rule
        run_campaign(calibration_settings(ledger=path, resume=True, rule=BayesianRule(min_rollouts=10, max_rollouts=39)))
    with pytest.raises(LedgerError, match="expected the same master seed"):
        run_campaign(calibration_settings(ledger=path, resume=True, master_seed=2))


def test_resume_with_only_a_larger_n_max_continues_the_same_evidence(tmp_path):
    # It was refused as another rule, and the rollouts of a rule that could not approve were lost.
    path = tmp_path / "r.sqlite"
    first = run_campaign(calibration_settings(ledger=path, fixed=True)).payload  # 40 rollouts: cannot approve
    longer = BayesianRule(min_rollouts=10, max_rollouts=100)
    resumed = run_campaign(calibration_settings(ledger=path, fixed=True, resume=True, rule=longer, allow_no_approval=False))
    fresh = run_campaign(calibration_settings(ledger=tmp_path / "fresh.sqlite", fixed=True, rule=longer))
    assert resumed.payload["rollouts_computed_now"] == 60 and first["rollouts_computed"] == 40
    assert {k: resumed.payload[k] for k in ("decision", "successes", "trials")} == \
        {k: fresh.payload[k] for k in ("decision", "successes", "trials")}
    assert [r.seed for r in resumed.results] == [r.seed for r in fresh.results]
    with Ledger(path, create=False) as led:
        old, new = led.campaigns()
        assert old.summary["trials"] == 40 and new.rule["max_rollouts"] == 100  # the old campaign as it was


def test_resume_of_a_finished_campaign_recomputes_nothing(tmp_path):
    path = tmp_path / "r.sqlite"
    first = run_campaign(calibration_settings(ledger=path, fixed=True)).payload
    again = run_campaign(calibration_settings(ledger=path, fixed=True, resume=True)).payload
    assert again["rollouts_computed_now"] == 0
    assert again["decision"] == first["decision"] and again["successes"] == first["successes"]


@pytest.mark.slow
def test_sigkill_then_resume_equals_uninterrupted(tmp_path):
    args = ["validate", "--controller", "tuned-heuristic", "--conditions", "paper", "--fixed",
            "--max-rollouts", "80", "--min-rollouts", "10", "--seed", "5", "--workers", "2", "--quiet", "--json"]
    ref = tmp_path / "ref.sqlite"
    subprocess.run([CLEARANCE, *args, "--ledger", str(ref)], capture_output=True, check=False, timeout=300)
    killed = tmp_path / "killed.sqlite"
    proc = subprocess.Popen([CLEARANCE, *args, "--ledger", str(killed)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 120
    n = 0
    while time.time() < deadline:
        time.sleep(0.05)
        if not killed.exists():
            continue
        try:
            # read-only: never create or change the file the campaign is writing
            conn = sqlite3.connect(f"file:{killed}?mode=ro", uri=True, timeout=1)
            n = conn.execute("SELECT COUNT(*) FROM rollouts").fetchone()[0]
            conn.close()
        except sqlite3.Error:
            continue
        if n >= 15:
            break
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert 0 < len(rows(killed)) < 80
    out = subprocess.run([CLEARANCE, *args, "--ledger", str(killed), "--resume"], capture_output=True, text=True,
                         timeout=300)
    assert_decided(out)
    assert rows(killed) == rows(ref)


@pytest.mark.parametrize(("controller", "conditions"), [("random", "paper"), ("tuned-heuristic", "nominal")])
def test_rollouts_computed_are_about_the_rollouts_needed(controller, conditions):
    # The demo computed 97 rollouts for a decision at n = 30, highway-env 68: every slot of every
    # worker's batch ran ahead of the evidence. Indices are now handed out only below the earliest n
    # at which the rule could stop, plus one a worker; the evidence is the same.
    import clearance

    verdict = clearance.validate(controller, conditions=conditions, workers=2)
    computed = verdict.to_dict()["rollouts_computed"]
    assert verdict.decision in ("approve", "reject") and verdict.trials <= computed <= verdict.trials + 2
    fixed = clearance.validate(controller, conditions=conditions, workers=1, fixed=True, max_rollouts=verdict.trials,
                               min_rollouts=verdict.trials, allow_no_approval=True, batch_size=1)
    assert [r.seed for r in verdict.rollouts[:verdict.trials]] == [r.seed for r in fixed.rollouts]
    assert [r.safe for r in verdict.rollouts[:verdict.trials]] == [r.safe for r in fixed.rollouts]


@pytest.mark.parametrize("how", ["removed", "replaced"])
def test_a_ledger_removed_or_replaced_mid_campaign_gives_no_verdict(tmp_path, how):
    """Every row would have gone to a file nobody can find: exit 4, never a verdict naming it."""
    path = tmp_path / "l.sqlite"
    done = []

    def meddle(progress):
        if progress.n >= 3 and not done:
            done.append(True)
            if how == "removed":
                path.unlink()
            else:
                (tmp_path / "other").write_bytes(b"")
                os.replace(tmp_path / "other", path)

    with pytest.raises(RuntimeFailure, match="removed or replaced while the campaign ran"):
        run_campaign(calibration_settings(ledger=path, fixed=True), progress=meddle)
    assert done
