"""A sequential campaign that stops on its regimes (``validate --regimes``, not ``--fixed``): it
runs until every regime is settled fit or one unfit, each row records its regime inside the
chain, the stored decision is recomputed from the rows' regimes on every read, ``audit`` checks
each recorded regime against the one its ζ or seed tree gives, and ``--resume`` continues it."""

import json
import sqlite3

import pytest

import clearance
import clearance.api  # its settings(), which the package does not import until asked
from clearance.errors import InvalidInputError, LedgerError
from clearance.evidence import Ledger
from clearance.stats.regime_sequential import REGIME_LOOK_EVERY
from tests.cli.helpers import assert_decided, assert_one_line_error, run_cli, run_json

#: The issue's case on the calibration domain: one regime at 0.85 with 20 % of G, three at 0.99
#: (the average 0.962 passes p0 = 0.95).
ONE_UNFIT = """name = "one-unfit"
base = "p0.95"
[[scenario]]
name = "unfit"
weight = 0.2
conditions = { capability = 0.85 }
[[scenario]]
name = "fit a"
weight = 0.2666666666666667
conditions = { capability = 0.99 }
[[scenario]]
name = "fit b"
weight = 0.2666666666666667
conditions = { capability = 0.99 }
[[scenario]]
name = "fit c"
weight = 0.2666666666666667
conditions = { capability = 0.99 }
"""
#: A controller fit in both bins of a parameter.
SPREAD = 'name = "spread"\nbase = "p0.95"\n[conditions]\ncapability = {uniform = [0.985, 1.0]}\n'


@pytest.fixture
def files(tmp_path):
    (tmp_path / "unfit.toml").write_text(ONE_UNFIT)
    (tmp_path / "spread.toml").write_text(SPREAD)
    return tmp_path


def _validate(files, conditions, regimes, **kw):
    return clearance.validate("candidate-1", domain="calibration", conditions=str(files / conditions),
                              regimes=regimes, max_rollouts=kw.pop("max_rollouts", 400), workers=1, **kw)


def test_the_campaign_stops_at_a_look_when_every_regime_is_settled(files, tmp_path):
    ledger = tmp_path / "l.sqlite"
    v = _validate(files, "spread.toml", "capability:0.9925", ledger=ledger)
    assert v.regimes is not None and v.decision == v.regimes.decision == "approve"
    n = v.stopping_time
    assert n is not None and (n - 30) % REGIME_LOOK_EVERY == 0, n
    # The pooled rule alone would have approved earlier: the regimes took more evidence.
    plain = clearance.validate("candidate-1", domain="calibration", conditions=str(files / "spread.toml"),
                               max_rollouts=400, workers=1)
    assert plain.decision == "approve" and plain.stopping_time < n
    with Ledger(ledger, create=False, readonly=True) as led:
        c = led.campaign()
        assert c.regime_stopping is not None and c.regime_stopping.split == "capability:0.9925"
        rows = list(led.rollouts(c.id))
    assert all(r.extra["regime"] == int(r.conditions["capability"] >= 0.9925) for r in rows)
    assert sum(r.extra["regime"] == k for r in rows if r.index < n for k in (0, 1)) == n
    code, audit = run_json("audit", str(ledger), "--all")
    assert code == 0 and audit["clean"], audit
    code, listed = run_json("ledger", str(ledger))
    assert code == 0 and listed["campaigns"][0]["stopped_on_regimes"] == "capability:0.9925"
    table = run_cli("ledger", str(ledger)).stdout  # the cell may wrap: its two parts
    assert "sequential on" in table and "capability:0.9925" in table
    # Its report shows the regimes it stopped on without being asked.
    assert run_cli("report", str(ledger), "--out", str(tmp_path / "r.html")).returncode == 0
    html = (tmp_path / "r.html").read_text()
    assert "Every regime of capability: APPROVE" in html and "capability ≥ 0.9925" in html


def test_an_unfit_regime_the_average_hides_is_not_approved(files):
    """The same seed: the pooled rule approves (its average passes), the regime rule rejects."""
    plain = clearance.validate("candidate-1", domain="calibration", conditions=str(files / "unfit.toml"),
                               max_rollouts=500, workers=1, seed=3)
    assert plain.decision == "approve"
    v = _validate(files, "unfit.toml", "scenarios", max_rollouts=500, seed=3)
    assert v.decision == "reject" and v.regimes.blocking == "unfit"
    assert v.stopping_time is not None and v.stopping_time > plain.stopping_time


def test_a_paused_campaign_resumes_to_the_decision_of_one_run(files, tmp_path):
    whole = _validate(files, "spread.toml", "capability:0.9925", ledger=tmp_path / "whole.sqlite")
    path = tmp_path / "parts.sqlite"
    s = clearance.api.settings("candidate-1", domain="calibration", conditions=str(files / "spread.toml"),
                               regimes="capability:0.9925", max_rollouts=400, workers=1, ledger=path)
    from dataclasses import replace

    from clearance.campaign import run_campaign

    first = run_campaign(replace(s, stop_after=45))
    assert first.result.paused and first.result.trials == 45
    resumed = _validate(files, "spread.toml", "capability:0.9925", ledger=path, resume=True)
    assert (resumed.decision, resumed.stopping_time, resumed.successes) == \
        (whole.decision, whole.stopping_time, whole.successes)


def test_resuming_it_without_its_regimes_is_refused_naming_them(files, tmp_path):
    ledger = tmp_path / "l.sqlite"
    argv = ["validate", "--domain", "calibration", "--controller", "candidate-1", "--conditions",
            str(files / "spread.toml"), "--max-rollouts", "400", "--workers", "1", "--ledger", str(ledger)]
    assert_decided(run_cli(*argv, "--regimes", "capability:0.9925"))
    assert_one_line_error(run_cli(*argv, "--resume"), 2, "same decision rule", "regimes")


def test_the_cli_and_the_api_run_the_same_regime_campaign(files):
    code, cli = run_json("validate", "--domain", "calibration", "--controller", "candidate-1", "--conditions",
                         str(files / "unfit.toml"), "--regimes", "scenarios", "--max-rollouts", "500", "--workers", "1",
                         "--seed", "3")
    api = _validate(files, "unfit.toml", "scenarios", max_rollouts=500, seed=3).to_dict()
    assert code == 1 and cli["decision"] == "reject"
    drop = ("wall_seconds", "rollouts_computed_now", "rollouts_computed")
    assert {k: v for k, v in cli.items() if k not in drop} == {k: v for k, v in api.items() if k not in drop}


def test_a_fixed_campaign_is_judged_on_its_regimes_after_as_before(files, tmp_path):
    v = _validate(files, "unfit.toml", "scenarios", max_rollouts=120, fixed=True, allow_no_approval=True,
                  ledger=tmp_path / "f.sqlite")
    assert v.trials == 120 and v.regimes is not None
    with Ledger(tmp_path / "f.sqlite", create=False, readonly=True) as led:
        assert led.campaign().regime_stopping is None
    with pytest.raises(InvalidInputError, match="sequential campaign"):
        clearance.api.settings("candidate-1", domain="calibration", conditions=str(files / "unfit.toml"),
                               regimes="scenarios", fixed=True, max_rollouts=120, allow_no_approval=True)


def _forge(path, sql, *params):
    """Edit the ledger as a forger without the key would, re-sealing nothing."""
    con = sqlite3.connect(path)
    con.execute(sql, params)
    con.commit()
    con.close()


def test_a_row_whose_regime_was_changed_is_caught(files, tmp_path):
    ledger = tmp_path / "l.sqlite"
    _validate(files, "spread.toml", "capability:0.9925", ledger=ledger)
    row = sqlite3.connect(ledger).execute("SELECT idx, extra_json FROM rollouts ORDER BY idx LIMIT 1").fetchone()
    extra = json.loads(row[1])
    extra["regime"] = 1 - extra["regime"]
    _forge(ledger, "UPDATE rollouts SET extra_json = ? WHERE idx = ?", json.dumps(extra), row[0])
    with pytest.raises(LedgerError, match="changed"):
        with Ledger(ledger, create=False, readonly=True) as led:
            list(led.rollouts(led.campaign().id))


def test_the_decision_and_the_audit_read_the_rows_regimes(files, tmp_path):
    """What the chain cannot say (a campaign re-chained by someone holding the key): the stored
    decision must be what the rows' regimes give, and each regime what the row's ζ gives."""
    from clearance.audit import regime_mismatches
    from clearance.evidence.chain import check_decision
    from clearance.rollout.recorded import recorded_task

    ledger = tmp_path / "l.sqlite"
    v = _validate(files, "spread.toml", "capability:0.9925", ledger=ledger)
    with Ledger(ledger, create=False, readonly=True) as led:
        c = led.campaign()
        rows = list(led.rollouts(c.id))
        safe = {r.index: r.safe for r in rows}
        regimes = {r.index: r.extra["regime"] for r in rows}
        check_decision(led, c, safe, regimes)  # as recorded: the decision stands
        with pytest.raises(LedgerError, match="a stored decision its rows do not give"):
            check_decision(led, c, safe, dict.fromkeys(regimes, 0))  # all rows in one regime: another stop
        with pytest.raises(LedgerError, match="regimes its rows do not give"):
            check_decision(led, c, safe, {i: k for i, k in regimes.items() if i})
        domain = clearance.domains.get_domain("calibration")
        task = recorded_task(c, domain, None, rows)
        assert regime_mismatches(c, task.conditions, rows) == []
        rows[0].extra["regime"] = 1 - rows[0].extra["regime"]
        (line,) = regime_mismatches(c, task.conditions, rows)
        assert line.startswith("row 0 regime: recorded") and "re-derived" in line
    assert v.stopping_time is not None


def test_the_engine_stops_where_the_benchs_independent_simulation_does(files):
    """``bench/regimes.py`` draws each rollout's regime and outcome from the seed tree without the
    engine (its column "drawn by G"): the engine's campaign on the same mixture and seed stops at
    the same look with the same decision."""
    bench = _bench()
    scenario = bench.SCENARIOS[0]
    assert scenario.capabilities == (0.85, 0.99, 0.99, 0.99)
    rule = bench.RegimeRule(max_rollouts=200, look_every=REGIME_LOOK_EVERY)
    for seed in (0, 1):
        v = _validate(files, "unfit.toml", "scenarios", max_rollouts=200, seed=seed)
        decision, n = bench._regime_campaign((scenario, seed, rule, False))
        assert (v.decision, v.trials) == (decision, n), seed


def test_allocated_rows_stop_where_the_benchs_least_settled_simulation_does(files):
    """``--allocate least-settled``: the bench's column "least settled" (its own simulation of the
    allocation from the seed tree) stops at the same look with the same decision."""
    bench = _bench()
    scenario = bench.SCENARIOS[0]
    rule = bench.RegimeRule(max_rollouts=200, look_every=REGIME_LOOK_EVERY)
    for seed in (0, 2):  # seed 2 ties two regimes' fit at the first look: the order breaks it
        v = _validate(files, "unfit.toml", "scenarios", max_rollouts=200, seed=seed, regime_allocation="least-settled")
        assert (v.decision, v.trials) == bench._regime_campaign((scenario, seed, rule, True)), seed
        assert v.result.regime_allocation == "least-settled"


def test_an_allocated_campaign_audits_clean_resumes_mid_block_and_its_allocation_is_checked(files, tmp_path):
    from dataclasses import replace

    from clearance.audit import regime_mismatches
    from clearance.campaign import run_campaign
    from clearance.rollout.recorded import recorded_task

    args = dict(domain="calibration", conditions=str(files / "unfit.toml"), regimes="scenarios", max_rollouts=120,
                workers=1, regime_allocation="least-settled", allow_no_approval=True)
    whole = clearance.validate("candidate-1", ledger=tmp_path / "whole.sqlite", **args)
    path = tmp_path / "parts.sqlite"
    first = run_campaign(replace(clearance.api.settings("candidate-1", ledger=path, **args), stop_after=45))
    assert first.result.paused and first.result.trials == 45  # inside the block of rows 40 … 49
    resumed = clearance.validate("candidate-1", ledger=path, resume=True, **args)
    assert (resumed.decision, resumed.trials, resumed.successes) == (whole.decision, whole.trials, whole.successes)
    code, audit = run_json("audit", str(path), "--all")
    assert code == 0 and audit["clean"], audit
    with Ledger(path, create=False, readonly=True) as led:
        c = led.campaign()
        assert c.regime_stopping.allocated
        rows = list(led.rollouts(c.id))
    # The first block takes turns; a row moved to another regime is not what its block was allocated.
    assert [r.extra["regime"] for r in rows[:8]] == [0, 1, 2, 3, 0, 1, 2, 3]
    task = recorded_task(c, clearance.domains.get_domain("calibration"), None, rows)
    assert task.components[35] == rows[35].extra["regime"]
    assert regime_mismatches(c, task.conditions, rows) == []
    rows[35].extra["regime"] = (rows[35].extra["regime"] + 1) % 4
    (line,) = regime_mismatches(c, task.conditions, rows[30:40], rows)
    assert line.startswith("row 35 regime: recorded") and "allocated" in line


def test_rows_allocated_to_bins_of_a_parameter_come_from_their_bin(files, tmp_path):
    """``--regimes PARAM:EDGES --allocate least-settled``: each row's ζ from G given its bin (the
    binned parameter truncated to the bin, the rest as G draws it), a block's rows in turn, and
    the audit re-simulates each row in its bin; the unfit bin the average hides is found."""
    (files / "wide.toml").write_text(SPREAD.replace("[0.985, 1.0]", "[0.8, 1.0]"))
    path = tmp_path / "bins.sqlite"
    args = dict(domain="calibration", conditions=str(files / "wide.toml"), regimes="capability:0.9", workers=1,
                regime_allocation="least-settled", allow_no_approval=True)
    v = clearance.validate("candidate-1", ledger=path, max_rollouts=300, **args)
    assert v.regimes.decision == "reject" and v.regimes.blocking == "capability < 0.9"
    with Ledger(path, create=False, readonly=True) as led:
        c = led.campaign()
        rows = list(led.rollouts(c.id))
    assert c.regime_stopping.allocated and c.conditions["parameters"]["capability"] == {"uniform": [0.8, 1.0]}
    assert [r.extra["regime"] for r in rows[:6]] == [0, 1, 0, 1, 0, 1]
    assert all((r.conditions["capability"] >= 0.9) == (r.extra["regime"] == 1) for r in rows)
    assert all(0.8 <= r.conditions["capability"] <= 1.0 for r in rows)
    code, audit = run_json("audit", str(path), "--all")
    assert code == 0 and audit["clean"], audit
    # A row's ζ moved into the other bin, re-chained with the key, is re-simulated in its own bin.
    from tests.evidence.test_tamper import rechain

    conn = sqlite3.connect(path)
    conn.row_factory = sqlite3.Row
    (zeta,) = conn.execute("SELECT conditions_json FROM rollouts WHERE idx = 4").fetchone()
    forged = {**json.loads(zeta), "capability": 0.95}
    with conn:
        conn.execute("UPDATE rollouts SET conditions_json = ? WHERE idx = 4",
                     (json.dumps(forged, sort_keys=True, separators=(",", ":")),))
        rechain(conn)
    conn.close()
    code, audit = run_json("audit", str(path), "--all")
    assert code == 4 and any("row 4" in m and "capability" in m for m in audit["mismatches"]), audit


def test_binned_rows_resume_mid_block_to_the_decision_of_one_run(files, tmp_path):
    from dataclasses import replace

    from clearance.campaign import run_campaign

    args = dict(domain="calibration", conditions=str(files / "spread.toml"), regimes="capability:0.9925",
                max_rollouts=200, workers=1, regime_allocation="least-settled")
    whole = clearance.validate("candidate-1", ledger=tmp_path / "whole.sqlite", **args)
    path = tmp_path / "parts.sqlite"
    first = run_campaign(replace(clearance.api.settings("candidate-1", ledger=path, **args), stop_after=35))
    assert first.result.paused and first.result.trials == 35
    resumed = clearance.validate("candidate-1", ledger=path, resume=True, **args)
    assert (resumed.decision, resumed.trials, resumed.successes) == (whole.decision, whole.trials, whole.successes)
    assert whole.regimes.decision == "approve"  # fit in both bins


def test_allocation_is_refused_where_a_row_cannot_be_drawn_from_its_regime(files, tmp_path):
    with pytest.raises(InvalidInputError, match="positive probability"):  # G never reaches capability < 0.5
        clearance.api.settings("candidate-1", domain="calibration", conditions=str(files / "spread.toml"),
                               regimes="capability:0.5", regime_allocation="least-settled")
    with pytest.raises(InvalidInputError, match="product distribution"):
        clearance.api.settings("candidate-1", domain="calibration", conditions=str(files / "unfit.toml"),
                               regimes="capability:0.9", regime_allocation="least-settled")
    cycle = tmp_path / "cycle.toml"
    cycle.write_text(ONE_UNFIT.replace('base = "p0.95"', 'base = "p0.95"\nallocation = "cycle"')
                     .replace("weight = 0.2666666666666667\n", "").replace("weight = 0.2\n", ""))
    with pytest.raises(InvalidInputError, match="cycle"):
        clearance.api.settings("candidate-1", domain="calibration", conditions=str(cycle), regimes="scenarios",
                               regime_allocation="least-settled")
    with pytest.raises(InvalidInputError, match="with --regimes"):
        clearance.api.settings("candidate-1", domain="calibration", regime_allocation="least-settled")


def _bench():
    """``bench/regimes.py`` as a module (the bench is a script, not a package)."""
    import importlib.util
    import pathlib
    import sys

    path = pathlib.Path(__file__).parents[1] / "bench" / "regimes.py"
    spec = importlib.util.spec_from_file_location("bench_regimes", path)
    bench = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = bench  # its dataclasses look their module up
    try:
        spec.loader.exec_module(bench)
    finally:
        del sys.modules[spec.name]
    return bench
