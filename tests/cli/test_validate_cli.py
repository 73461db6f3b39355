from tests.cli.helpers import assert_decided, assert_matches_output_schema, assert_one_line_error, run_cli, run_json

FAST = ["--min-rollouts", "5", "--max-rollouts", "12", "--allow-no-approval", "--workers", "2", "--quiet"]


def test_validate_end_to_end_json(tmp_path):
    ledger = tmp_path / "l.sqlite"
    code, out = run_json("validate", "--controller", "tuned-heuristic", "--conditions", "paper", *FAST,
                         "--ledger", str(ledger))
    assert code == {"approve": 0, "reject": 1, "continue": 3}[out["decision"]]
    for key in ("decision", "stopping_time", "trials", "successes", "failures", "approval_probability",
                "false_approval_risk", "posterior_alpha", "posterior_beta", "constraint_pass_rates",
                "end_reasons", "mean_reward", "rollouts_computed", "steps", "wall_seconds", "campaign_id", "ledger"):
        assert key in out, key
    assert out["posterior_alpha"] == 1 + out["successes"]
    assert set(out["constraint_pass_rates"]) == {"position", "vertical_speed", "pitch", "horizontal_speed",
                                                 "left_contact", "right_contact"}
    code, listing = run_json("ledger", str(ledger))
    assert code == 0 and listing["campaigns"][0]["rollouts"] >= out["trials"]


def test_validate_fixed_reports_both(tmp_path):
    code, out = run_json("validate", "--controller", "random", "--conditions", "nominal", "--fixed", *FAST)
    assert out["decision"] == "reject" and code == 1
    assert out["trials"] == 12 and "sequential_stopping_time" in out
    assert out["empirical_success_rate"] == 0.0


def test_validate_table_output():
    proc = run_cli("validate", "--controller", "heuristic", "--conditions", "nominal", *FAST)
    assert_decided(proc)
    assert "approval probability" in proc.stdout and "pass rate per constraint" in proc.stdout


def _ledger_rows(ledger):
    """Every campaign and rollout row of a ledger, as stored (the file's bytes move with WAL checkpoints)."""
    import sqlite3

    with sqlite3.connect(ledger) as conn:
        return (conn.execute("SELECT * FROM campaigns ORDER BY id").fetchall(),
                conn.execute("SELECT * FROM rollouts ORDER BY campaign_id, idx").fetchall())


def test_resume_after_finish_and_mismatch(tmp_path):
    ledger = tmp_path / "l.sqlite"
    run_json("validate", "--controller", "tuned-heuristic", *FAST, "--ledger", str(ledger))
    before = _ledger_rows(ledger)
    proc = run_cli("validate", "--controller", "heuristic", *FAST, "--ledger", str(ledger), "--resume")
    assert_one_line_error(proc, 2, "expected the same controller hash as campaign 1")
    proc = run_cli("validate", "--controller", "tuned-heuristic", *FAST, "--p0", "0.9", "--ledger", str(ledger),
                   "--resume")
    assert_one_line_error(proc, 2, "expected the same decision rule")
    proc = run_cli("validate", "--controller", "tuned-heuristic", "--conditions", "stress", *FAST,
                   "--ledger", str(ledger), "--resume")
    assert_one_line_error(proc, 2, "expected the same condition distribution")
    assert _ledger_rows(ledger) == before  # every refused resume left every row and campaign as it was
    code, out = run_json("validate", "--controller", "tuned-heuristic", *FAST, "--ledger", str(ledger), "--resume")
    assert out["campaign_id"] == 1 and out["rollouts_computed_now"] == 0


def test_ledger_export(tmp_path):
    ledger = tmp_path / "l.sqlite"
    run_json("validate", "--controller", "tuned-heuristic", *FAST, "--ledger", str(ledger))
    code, out = run_json("ledger", str(ledger), "--export", str(tmp_path / "x.csv"))
    assert code == 0 and (tmp_path / "x.csv").read_text().startswith("idx,seed,safe")


def _bad_toml(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_bad_validate_inputs(tmp_path):
    notledger = tmp_path / "notes.txt"
    notledger.write_text("precious")
    cases = [
        (["--controller", "nope"], "expected a built-in controller among"),
        (["--controller", "sb3:/nonexistent.zip"], "expected an existing SB3 model file"),
        (["--controller", "tests.policies.user_controllers:WrongSize"], "8-dimensional observations"),
        (["--controller", "tuned-heuristic", "--conditions", "windy"], "expected conditions among"),
        (["--controller", "tuned-heuristic", "--conditions", _bad_toml(tmp_path, "c.toml", "[conditions\n")],
         "expected a valid TOML conditions file"),
        (["--controller", "tuned-heuristic", "--conditions",
          _bad_toml(tmp_path, "u.toml", "[conditions]\nmoon_phase = 2\n")], "expected condition parameters among"),
        (["--controller", "tuned-heuristic", "--conditions",
          _bad_toml(tmp_path, "g.toml", "[conditions]\ngravity = -20\n")], "expected gravity within (-12, 0)"),
        (["--controller", "tuned-heuristic", "--spec", _bad_toml(tmp_path, "s.toml", "[[constraint]]\nquantity = 'x'\n")],
         "expected exactly one of abs_max, min, max"),
        (["--controller", "tuned-heuristic", "--spec",
          _bad_toml(tmp_path, "s2.toml", "[[constraint]]\nquantity = 'altitude'\nmax = 1\n")],
         "expected spec quantities among"),
        (["--controller", "tuned-heuristic", "--spec",
          _bad_toml(tmp_path, "s3.toml", "[[constraint]]\nquantity = 'x'\nabs_max = 'wide'\n")],
         "expected a finite number for x.bound"),
        (["--controller", "tuned-heuristic", "--spec", _bad_toml(tmp_path, "s4.toml", "colour = 1\n")],
         "expected only the keys constraint, name in a spec file"),
        (["--controller", "tuned-heuristic", "--ledger", "/nonexistent/dir/l.sqlite"], "existing directory"),
        (["--controller", "tuned-heuristic", "--ledger", str(notledger)], "not SQLite"),
        (["--controller", "tuned-heuristic", "--ledger", str(tmp_path / "none.sqlite"), "--resume"],
         "expected an existing ledger to resume"),
        (["--controller", "tuned-heuristic", "--resume"], "expected --ledger PATH with --resume"),
        (["--controller", "tuned-heuristic", "--seed", "-1"], "master seed"),
        (["--controller", "tuned-heuristic", "--workers", "0"], "--workers: expected an integer in 1 … 1024"),
        (["--controller", "tuned-heuristic", "--on-error", "ignore"], "expected one of"),
        (["--controller", "tuned-heuristic", "--domain", "mars"], "expected a domain among"),
    ]
    for extra, fragment in cases:
        proc = run_cli("validate", *FAST, *extra)
        assert_one_line_error(proc, 2, fragment)
    assert notledger.read_text() == "precious"


def test_demo_is_a_validation_of_both_zoos():
    code, out = run_json("demo")
    assert_matches_output_schema(out)
    verdicts = out["demo"]
    assert [v["zoo"] for v in verdicts] == ["reward zoo", "safe zoo"]  # shipped in the package: everywhere
    for v in verdicts:
        assert v["conditions"] == "paper"
        assert v["controller"]["kind"] == "exported"
    # The demo's exit code is the last (the safe zoo's) decision.
    assert code == {"approve": 0, "reject": 1, "continue": 3}[verdicts[-1]["decision"]]
