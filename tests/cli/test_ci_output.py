"""The CLI in CI: progress lines without a TTY, -q/-v, --summary-md, versioned JSON, exports."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import pytest

from tests.cli.helpers import assert_decided, assert_exit_says_decision, run_cli

jsonschema = pytest.importorskip("jsonschema")
SCHEMA = json.loads(resources.files("clearance").joinpath("schemas/output-v1.json").read_text())


@pytest.fixture(scope="module")
def ledger(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("ci") / "l.sqlite"
    proc = run_cli("validate", "--controller", "tuned-heuristic", "--max-rollouts", "40", "--allow-no-approval", "--fixed", "--ledger",
                   str(path), "--quiet")
    assert_decided(proc)
    return path


def _json(*args: str) -> dict:
    proc = run_cli(*args, "--json")
    assert proc.returncode in (0, 1, 3) and "Traceback" not in proc.stderr, (args, proc.stderr)
    payload = json.loads(proc.stdout)
    if isinstance(payload.get("decision"), str):  # a command that decides exits with its decision
        assert_exit_says_decision(proc.returncode, payload)
    return payload


def test_every_commands_json_validates_against_the_shipped_schema(ledger, tmp_path):
    outputs = [
        _json("posterior", "--successes", "98", "--trials", "100"),
        _json("sequential", "--outcomes", "1" * 31),
        _json("oc", "--p", "0.9", "0.95"),
        _json("boundary", "--trials", "100"),
        _json("predict", "--successes", "40", "--trials", "41"),
        _json("plan"),
        _json("design", "--max-budget", "120", "--power", "0.3"),
        _json("validate", "--controller", "tuned-heuristic", "--max-rollouts", "30", "--allow-no-approval"),
        _json("ledger", str(ledger)),
        _json("ledger", str(ledger), "--export", str(tmp_path / "rows.jsonl")),
        _json("report", str(ledger), "--out", str(tmp_path / "r.html")),
        _json("audit", str(ledger), "--sample", "3", "--seed", "1"),
        _json("replay", str(ledger), "--index", "2"),
        _json("domains"),  # (demo's: tests/cli/test_validate_cli.py, where it runs anyway)
        _json("compare", str(ledger), f"{ledger}:1"),
    ]
    validator = jsonschema.Draft202012Validator(SCHEMA)
    for out in outputs:
        errors = sorted(validator.iter_errors(out), key=str)
        assert not errors, (out.get("command"), [e.message for e in errors][:3])
        assert out["schema_version"] == 1
    assert {o["command"] for o in outputs} >= {"posterior", "validate", "ledger", "report", "audit"}
    # One shape: the rule is nested the same way wherever a rule decides.
    rules = [o["rule"] for o in outputs if "rule" in o and o["command"] != "design"]
    assert len(rules) >= 7 and all(r["rule"] == "bayes" and r["p0"] == 0.95 for r in rules)


def test_a_wrong_output_fails_the_schema():
    validator = jsonschema.Draft202012Validator(SCHEMA)
    assert list(validator.iter_errors({"schema_version": 1, "command": "validate", "decision": "maybe"}))
    assert list(validator.iter_errors({"command": "posterior"}))


def test_without_a_tty_progress_lines_go_to_stderr():
    proc = run_cli("validate", "--controller", "tuned-heuristic", "--max-rollouts", "60", "--fixed", "--json",
                   env={"CLEARANCE_PROGRESS_SECONDS": "0"})
    lines = [line for line in proc.stderr.splitlines() if line.startswith("clearance: n ")]
    assert len(lines) >= 10, proc.stderr
    assert lines[-1].startswith("clearance: n 60/60") and "rollouts/s" in lines[-1] and "done" in lines[-1]
    assert json.loads(proc.stdout)["trials"] == 60  # stdout stays one JSON object


def test_quiet_and_verbose():
    quiet = run_cli("-q", "posterior", "--successes", "98", "--trials", "100")
    assert quiet.returncode == 3 and quiet.stdout == "" and quiet.stderr == ""
    verbose = run_cli("-v", "validate", "--controller", "tuned-heuristic", "--max-rollouts", "30", "--allow-no-approval")
    assert "sha256" in verbose.stderr and verbose.stdout.startswith(("INCONCLUSIVE", "APPROVE"))
    # One -q: written after the command it is the global one, the last of -v / -q given wins.
    hushed = run_cli("-v", "validate", "--controller", "tuned-heuristic", "--max-rollouts", "30", "--allow-no-approval",
                     "-q")
    assert "sha256" not in hushed.stderr and hushed.stdout.startswith(("INCONCLUSIVE", "APPROVE"))


def test_summary_md_appends_a_markdown_verdict(tmp_path):
    summary = tmp_path / "summary.md"
    summary.write_text("# job summary\n\nearlier step\n\n")
    proc = run_cli("validate", "--controller", "tuned-heuristic", "--max-rollouts", "40", "--allow-no-approval", "--summary-md", str(summary),
                   "--quiet")
    text = summary.read_text()
    assert text.startswith("# job summary\n\nearlier step")  # nothing lost
    assert "### clearance: " in text and "| constraint | pass rate |" in text and "| pitch |" in text
    decision = {0: "APPROVE", 1: "REJECT", 3: "INCONCLUSIVE"}[proc.returncode]
    assert f"clearance: {decision}" in text
    bad = run_cli("validate", "--controller", "tuned-heuristic", "--summary-md", str(tmp_path / "no" / "x.md"))
    assert bad.returncode == 2 and "--summary-md" in bad.stderr


def test_parquet_and_jsonl_exports_round_trip_the_row_count(ledger, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    listed = _json("ledger", str(ledger))["campaigns"][0]["rollouts"]
    out = _json("ledger", str(ledger), "--export", str(tmp_path / "rows.parquet"))
    table = pq.read_table(tmp_path / "rows.parquet")
    assert table.num_rows == listed == out["rollouts"]
    assert {"idx", "safe", "zeta.wind_power", "touchdown.x", "pass.pitch"} <= set(table.schema.names)
    _json("ledger", str(ledger), "--export", str(tmp_path / "rows.jsonl"))
    rows = [json.loads(line) for line in (tmp_path / "rows.jsonl").read_text().splitlines()]
    assert len(rows) == listed and rows[0]["idx"] == 0


def test_compare_ranks_campaigns_side_by_side(ledger, tmp_path):
    strong = tmp_path / "strong.sqlite"
    run_cli("validate", "--controller", "expert-heuristic", "--max-rollouts", "40", "--allow-no-approval", "--fixed", "--ledger", str(strong),
            "--quiet", "--seed", "5")
    out = _json("compare", str(ledger), str(strong), "--out", str(tmp_path / "compare.html"))
    rows = out["campaigns"]
    assert [r["rank"] for r in rows] == [1, 2]
    assert rows[0]["approval_probability"] >= rows[1]["approval_probability"]
    assert sum(r["probability_best"] for r in rows) == pytest.approx(1.0, abs=1e-6)
    page = (tmp_path / "compare.html").read_text()
    assert "data:image/png;base64," in page and "Per-constraint pass rates" in page
    bad = run_cli("compare", str(tmp_path / "missing.sqlite"))
    assert bad.returncode == 2 and "expected an existing ledger file" in bad.stderr
