"""``clearance monitor`` as a user meets it: an approved campaign, field outcomes in a file or on
standard input, the alarm as exit 1, a state that survives restarts, and every refusal one line."""

import json

import numpy as np
import pytest

from tests.cli.helpers import assert_matches_output_schema, assert_one_line_error, run_cli, run_json


def _validate(tmp_path, conditions, name="l.db"):
    ledger = tmp_path / name
    proc = run_cli("validate", "--domain", "calibration", "--controller", "candidate-1", "--conditions", conditions,
                   "--ledger", str(ledger), "--workers", "1", "-q")
    return ledger, proc.returncode


@pytest.fixture
def approved(tmp_path):
    ledger, code = _validate(tmp_path, "p0.99")
    assert code == 0
    return ledger


def _stream(path, p, n, seed, *, ids=False, start=0):
    rng = np.random.default_rng(seed)
    lines = [json.dumps({"safe": bool(u < p), **({"episode": start + i} if ids else {})})
             for i, u in enumerate(rng.random(n))]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_degraded_stream_raises_the_alarm_and_the_state_keeps_it(tmp_path, approved):
    field = _stream(tmp_path / "field.jsonl", 0.85, 2000, seed=1)
    code, out = run_json("monitor", str(approved), "--outcomes", str(field))
    assert code == 1 and out["alarm"] is not None
    assert_matches_output_schema(out)
    # The alarm ended the run: nothing after it was read.
    assert out["read"] == out["episodes"] == out["alarm"]["episode"] < 2000
    state = json.loads((tmp_path / "l.db.monitor-1.json").read_text())
    assert state["in_alarm"] and len(state["alarms"]) == 1
    # Run again: still in alarm, nothing read, exit 1; --reset re-arms it (recorded).
    proc = run_cli("monitor", str(approved), "--outcomes", str(field))
    assert proc.returncode == 1 and "ALARM (still)" in proc.stdout
    healthy = _stream(tmp_path / "ok.jsonl", 0.999, 300, seed=2)
    code, out = run_json("monitor", str(approved), "--outcomes", str(healthy), "--reset")
    assert code == 0 and out["alarm"] is None and out["read"] == 300
    state = json.loads((tmp_path / "l.db.monitor-1.json").read_text())
    assert not state["in_alarm"] and len(state["resets"]) == 1 and len(state["alarms"]) == 1


def test_a_restart_continues_where_the_last_run_stopped(tmp_path, approved):
    whole = _stream(tmp_path / "whole.jsonl", 0.93, 400, seed=3).read_text().splitlines()
    (tmp_path / "a.jsonl").write_text("\n".join(whole[:150]) + "\n")
    (tmp_path / "b.jsonl").write_text("\n".join(whole[150:]) + "\n")
    one = tmp_path / "one.json"
    _, single = run_json("monitor", str(approved), "--outcomes", str(tmp_path / "whole.jsonl"), "--state", str(one))
    run_json("monitor", str(approved), "--outcomes", str(tmp_path / "a.jsonl"))
    _, second = run_json("monitor", str(approved), "--outcomes", str(tmp_path / "b.jsonl"))
    assert (second["episodes"], second["statistic"], second["alarm"] is None) == \
        (single["episodes"], single["statistic"], single["alarm"] is None)


def test_episode_ids_make_a_replayed_source_count_once(tmp_path, approved):
    field = _stream(tmp_path / "f.jsonl", 0.97, 100, seed=4, ids=True)
    _, first = run_json("monitor", str(approved), "--outcomes", str(field))
    _, again = run_json("monitor", str(approved), "--outcomes", str(field))
    assert first["episodes"] == again["episodes"] == 100 and again["skipped"] == 100


def test_standard_input_and_csv_and_an_export_are_read(tmp_path, approved, monkeypatch):
    import io

    monkeypatch.setattr("sys.stdin", io.StringIO("episode,safe,zeta.wind\n1,true,3.5\n2,0,9.0\n"))
    code, out = run_json("monitor", str(approved))
    assert code == 0 and out["episodes"] == 2 and out["unsafe"] == 1
    # A campaign under other conditions, exported, stands in for the field.
    harsh, _ = _validate(tmp_path, "p0.90", name="harsh.db")
    for suffix in (".jsonl", ".csv"):
        export = tmp_path / f"rows{suffix}"
        assert run_cli("ledger", str(harsh), "--export", str(export)).returncode == 0
        code, out = run_json("monitor", str(approved), "--outcomes", str(export), "--state", str(tmp_path / f"{suffix}.s"))
        assert out["read"] == len(export.read_text().splitlines()) - (suffix == ".csv") or out["alarm"]


@pytest.mark.parametrize("text, fragment", [("{\"safe\": \"maybe\"}\n", "line 1"),
                                            ("{\"safe\": true}\n{\"unsafe\": 1}\n", "line 2"),
                                            ("a,b\n1,2\n", "safe column"),
                                            ("{\"safe\": true, \"zeta\": {\"w\": [1]}}\n", "zeta.w"),
                                            ("safe\ntrue,1\n", "1 CSV fields")])
def test_a_bad_line_is_one_line_exit_2_and_keeps_what_was_counted(tmp_path, approved, text, fragment):
    field = tmp_path / "bad.jsonl"
    field.write_text(text)
    proc = run_cli("monitor", str(approved), "--outcomes", str(field))
    assert_one_line_error(proc, 2, fragment)


def test_refusals(tmp_path, approved):
    rejected, code = _validate(tmp_path, "p0.90", name="rej.db")
    assert code == 1
    assert_one_line_error(run_cli("monitor", str(rejected), "--design"), 2, "an approved campaign", "reject")
    assert_one_line_error(run_cli("monitor", str(tmp_path / "none.db")), 2, "an existing ledger")
    assert_one_line_error(run_cli("monitor", str(approved), "--degraded", "0.97"), 2, "--degraded")
    assert_one_line_error(run_cli("monitor", str(approved), "--outcomes", str(tmp_path)), 2, "a file of field")
    assert_one_line_error(run_cli("monitor", str(approved), "--outcomes", "/dev/zero"), 2, "a file of field")
    assert_one_line_error(run_cli("monitor"), 2, "an approved campaign")
    # A state written with another design is not silently continued.
    field = _stream(tmp_path / "f.jsonl", 0.99, 10, seed=5)
    run_cli("monitor", str(approved), "--outcomes", str(field))
    assert_one_line_error(run_cli("monitor", str(approved), "--outcomes", str(field), "--arl", "5000"), 2, "--reset")


def test_the_design_table_alone(approved):
    code, out = run_json("monitor", "--design", "--p0", "0.95", "--arl", "2000")
    assert code == 0 and out["design"]["required_arl"] == 2000
    rows = {r["role"]: r for r in out["table"]}
    assert rows["in control (false alarms)"]["average_run_length"] >= 2000
    assert rows["designed for"]["p"] == pytest.approx(0.92)
    code, out = run_json("monitor", str(approved), "--design")
    assert code == 0 and out["table"][0]["role"] == "posterior mean"
    assert_matches_output_schema(out)


def test_a_state_that_cannot_be_written_is_one_line(tmp_path, approved):
    field = _stream(tmp_path / "f.jsonl", 0.99, 5, seed=6)
    proc = run_cli("monitor", str(approved), "--outcomes", str(field), "--state", str(tmp_path / "no" / "dir" / "s.json"))
    assert_one_line_error(proc, 2, "monitor's state")
