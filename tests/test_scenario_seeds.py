"""A scenario suite whose scenarios name their own reset seeds (issue 36: "a list of ζ, optionally
with seeds per scenario"): each scenario's rollouts reset from its seeds in turn, the row records
the seed it ran with, audit and replay re-simulate from it, and a forged seed is refused."""

import json
import sqlite3

import pytest

from clearance.conditions import load_distribution_toml
from clearance.errors import ConfigError
from clearance.evidence import Ledger
from clearance.rollout.seeds import rollout_seeds
from tests.cli.helpers import assert_decided, assert_one_line_error, run_cli, run_json
from tests.evidence.test_tamper import rechain

SUITE = '''name = "seeded-suite"
base = "paper"
allocation = "{allocation}"

[[scenario]]
name = "calm"
conditions = {{ wind_power = 0.0, turbulence_power = 0.0 }}
seeds = [11, 42]

[[scenario]]
name = "gusts"
conditions = {{ wind_power = 8.0, turbulence_power = 0.8 }}
seeds = [7]

[[scenario]]
name = "from the seed tree"
conditions = {{ wind_power = 2.0 }}
'''


def suite(tmp_path, allocation="cycle"):
    path = tmp_path / f"suite-{allocation}.toml"
    path.write_text(SUITE.format(allocation=allocation))
    return path


def seeded_campaign(tmp_path):
    ledger = tmp_path / "l.db"
    proc = run_cli("validate", "--controller", "tuned-heuristic", "--conditions", str(suite(tmp_path)), "--fixed",
                   "--max-rollouts", "9", "--min-rollouts", "1", "--allow-no-approval", "--seed", "3",
                   "--ledger", str(ledger), "--json")
    assert_decided(proc)
    return ledger


def test_each_scenario_resets_from_its_own_seeds_in_turn(tmp_path):
    ledger = seeded_campaign(tmp_path)
    with Ledger(ledger, create=False, readonly=True) as led:
        rows = {r.index: r for r in led.rollouts(led.campaign().id)}
    assert [rows[i].seed for i in (0, 3, 6)] == [11, 42, 11]  # calm: its two seeds in turn
    assert [rows[i].seed for i in (1, 4, 7)] == [7, 7, 7]
    assert [rows[i].seed for i in (2, 5, 8)] == [rollout_seeds(3, i).env_seed for i in (2, 5, 8)]
    assert rows[0].conditions["wind_power"] == 0.0 and rows[1].conditions["wind_power"] == 8.0
    # Same scenario, same reset seed: the rest of the nuisance (sensor noise) is still each row's own.
    assert rows[0].record != rows[6].record
    code, audit = run_json("audit", str(ledger), "--all")
    assert code == 0 and audit["clean"], audit
    code, rep = run_json("replay", str(ledger), "--index", "3", "--out", str(tmp_path / "r.gif"))
    assert code == 0 and rep["matches"]


def test_a_forged_seed_is_refused_and_a_resume_continues_the_suite(tmp_path):
    ledger = seeded_campaign(tmp_path)
    proc = run_cli("validate", "--controller", "tuned-heuristic", "--conditions", str(suite(tmp_path)), "--fixed",
                   "--max-rollouts", "12", "--min-rollouts", "1", "--allow-no-approval", "--seed", "3",
                   "--ledger", str(ledger), "--resume", "--json")
    assert_decided(proc)
    assert json.loads(proc.stdout)["trials"] == 12
    (tmp_path / "b").mkdir()
    ledger = seeded_campaign(tmp_path / "b")  # one campaign: what the forger rewrites
    conn = sqlite3.connect(ledger)
    conn.row_factory = sqlite3.Row
    with conn:
        conn.execute("UPDATE rollouts SET seed = 12 WHERE idx = 0")
        rechain(conn)  # the key's holder: only the seed check can tell
    conn.close()
    assert_one_line_error(run_cli("audit", str(ledger), "--all"), 2, "row 0 whose seed")


def test_seeds_need_a_suite_run_in_turn_and_are_integers(tmp_path):
    with pytest.raises(ConfigError, match='allocation = "cycle"'):
        load_distribution_toml(suite(tmp_path, allocation="weights"))
    bad = tmp_path / "bad.toml"
    bad.write_text(SUITE.format(allocation="cycle").replace("seeds = [7]", "seeds = [-1]"))
    with pytest.raises(ConfigError, match=r"integers in \[0, 2\*\*32\)"):
        load_distribution_toml(bad)
    proc = run_cli("validate", "--controller", "tuned-heuristic", "--conditions", str(suite(tmp_path, "weights")))
    assert_one_line_error(proc, 2, "cycle")
