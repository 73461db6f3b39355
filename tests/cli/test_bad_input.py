"""The bad-input battery: every command, each case one line on stderr naming the offending
value, exit code 2, no traceback, and the ledger unchanged."""

import hashlib
import json
import zipfile

import pytest

from clearance.evidence import Ledger
from tests.cli.helpers import assert_one_line_error, run_cli, run_json

FAST = ["--min-rollouts", "5", "--max-rollouts", "8", "--allow-no-approval", "--workers", "1", "--quiet"]


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad")
    ledger = d / "ledger.sqlite"
    code, _ = run_json("validate", "--controller", "tuned-heuristic", *FAST, "--ledger", str(ledger))
    files = {
        "ledger": ledger,
        "text": d / "notes.txt",
        "empty_zip": d / "empty.zip",
        "trunc_zip": d / "trunc.zip",
        "wrong_zip": d / "wrong.zip",
        "bad_toml": d / "bad.toml",
        "types_toml": d / "types.toml",
        "unknown_toml": d / "unknown.toml",
        "spec_unknown_key": d / "spec_unknown.toml",
        "spec_bad_type": d / "spec_type.toml",
        "spec_unknown_quantity": d / "spec_q.toml",
        "outcomes_bad": d / "outcomes.txt",
        "empty_zoo": d / "zoo",
    }
    files["text"].write_text("precious notes")
    files["empty_zip"].write_bytes(b"")
    files["trunc_zip"].write_bytes(b"PK\x03\x04" + b"\x00" * 20)
    with zipfile.ZipFile(files["wrong_zip"], "w") as z:
        z.writestr("readme.txt", "not a model")
    files["bad_toml"].write_text("[conditions\nwind = 1")
    files["types_toml"].write_text('[conditions]\nwind_power = "strong"\n')
    files["unknown_toml"].write_text("[conditions]\nmoon_phase = 0.5\n")
    files["spec_unknown_key"].write_text("[[constraint]]\nquantity = 'x'\nabs_max = 0.2\nunits = 'm'\n")
    files["spec_bad_type"].write_text("[[constraint]]\nquantity = 'x'\nabs_max = [0.2]\n")
    files["spec_unknown_quantity"].write_text("[[constraint]]\nquantity = 'altitude'\nmax = 1.0\n")
    files["outcomes_bad"].write_text("1101x")
    files["empty_zoo"].mkdir()
    (files["empty_zoo"] / "manifest.json").write_text(json.dumps({"format": "clearance-zoo", "runs": {},
                                                                  "controllers": []}))
    return files


def digest(ledger) -> str:
    with Ledger(ledger, create=False, readonly=True) as led:
        rows = [c.__dict__ for c in led.campaigns()] + [r.__dict__ for c in led.campaigns() for r in led.rollouts(c.id)]
    return hashlib.sha256(json.dumps(rows, sort_keys=True, default=str).encode()).hexdigest()


def cases(w):
    L = str(w["ledger"])
    v = ["validate", "--controller", "tuned-heuristic", *FAST]
    return [
        # statistics commands: thresholds, counts, grids
        (["posterior", "--successes", "5", "--trials", "4"], "5"),
        (["posterior", "--successes", "-2", "--trials", "4"], "-2"),
        (["posterior", "--successes", "2.5", "--trials", "4"], "2.5"),
        (["posterior", "--successes", "2", "--trials", "four"], "four"),
        (["posterior", "--successes", "1", "--trials", "4", "--p0", "1.5"], "1.5"),
        (["posterior", "--successes", "1", "--trials", "4", "--p0", "0"], "0"),
        (["posterior", "--successes", "1", "--trials", "4", "--tau-accept", "1.0"], "1.0"),
        (["posterior", "--successes", "1", "--trials", "4", "--tau-reject", "0.99"], "0.99"),
        (["posterior", "--successes", "1", "--trials", "4", "--prior-alpha", "-1"], "-1"),
        (["posterior", "--successes", "1", "--trials", "4", "--prior-beta", "0"], "0"),
        (["posterior", "--successes", "1", "--trials", "4", "--min-rollouts", "0"], "0"),
        (["posterior", "--successes", "1", "--trials", "4", "--min-rollouts", "200"], "200"),
        (["sequential", "--outcomes", "10201"], "2"),
        (["sequential", "--outcomes-file", str(w["outcomes_bad"])], "x"),
        (["sequential", "--outcomes-file", "/no/such/file.txt"], "/no/such/file.txt"),
        (["oc", "--p-grid", "0.5:0.9"], "0.5:0.9"),
        (["oc", "--p-grid", "0.9:0.5:0.1"], "0.9:0.5:0.1"),
        (["oc", "--p-grid", "0:2:0.5"], "0:2:0.5"),
        (["oc", "--p", "-0.1"], "-0.1"),
        (["oc", "--rule", "sprt", "--p", "0.9", "--sprt-p1", "0.9"], "0.9"),
        (["boundary", "--trials", "500"], "500"),
        (["predict", "--successes", "10", "--trials", "5"], "10"),
        (["plan", "--assume-p", "1.2"], "1.2"),
        # validate: controllers and model files
        ([*v[:2], "ghost", *FAST], "ghost"),
        ([*v[:2], f"sb3:{w['empty_zip']}", *FAST], str(w["empty_zip"])),
        ([*v[:2], f"sb3:{w['trunc_zip']}", *FAST], str(w["trunc_zip"])),
        ([*v[:2], f"sb3:{w['wrong_zip']}", *FAST], str(w["wrong_zip"])),
        ([*v[:2], "sb3:/no/model.zip", *FAST], "/no/model.zip"),
        ([*v[:2], "tests.policies.user_controllers:WrongSize", *FAST], "WrongSize"),
        ([*v[:2], "no_such_module_abc:f", *FAST], "no_such_module_abc"),
        # validate: configs
        ([*v, "--conditions", "mars"], "mars"),
        ([*v, "--conditions", str(w["bad_toml"])], str(w["bad_toml"])),
        ([*v, "--conditions", str(w["types_toml"])], "strong"),
        ([*v, "--conditions", str(w["unknown_toml"])], "moon_phase"),
        ([*v, "--spec", str(w["spec_unknown_key"])], "units"),
        ([*v, "--spec", str(w["spec_bad_type"])], "[0.2]"),
        ([*v, "--spec", str(w["spec_unknown_quantity"])], "altitude"),
        ([*v, "--spec", "/no/spec.toml"], "/no/spec.toml"),
        # validate: ledger paths and resume mismatches
        ([*v, "--ledger", str(w["text"])], str(w["text"])),
        ([*v, "--ledger", "/no/dir/l.sqlite"], "/no/dir/l.sqlite"),
        ([*v, "--ledger", L, "--resume", "--seed", "7"], "master seed"),
        (["validate", "--controller", "heuristic", *FAST, "--ledger", L, "--resume"], "controller hash"),
        ([*v, "--ledger", L, "--resume", "--p0", "0.9"], "decision rule"),
        ([*v, "--ledger", L, "--resume", "--conditions", "nominal"], "condition distribution"),
        ([*v, "--ledger", L, "--resume", "--campaign", "42"], "campaign 42"),
        ([*v, "--workers", "0"], "0"),
        ([*v, "--seed", "-3"], "-3"),
        ([*v, "--stall-timeout", "0"], "0"),
        # report, replay, ledger, study, train, export
        (["report", str(w["text"]), "--out", str(w["text"]) + ".html"], str(w["text"])),
        (["report", L, "--campaign", "9", "--out", str(w["text"]) + ".html"], "9"),
        (["replay", L, "--index", "999"], "999"),
        (["replay", L, "--index", "-1"], "-1"),
        (["ledger", "/no/ledger.sqlite"], "/no/ledger.sqlite"),
        (["ledger", L, "--export", str(w["text"]) + ".xlsx"], ".xlsx"),
        (["study", "--zoo", str(w["empty_zoo"]), "--out", str(w["empty_zoo"]) + "-out"], str(w["empty_zoo"])),
        (["study", "--zoo", "/no/zoo", "--out", "/tmp/never"], "/no/zoo"),
        (["train", "--algo", "a3c"], "a3c"),
        (["train", "--algo", "ppo", "--timesteps", "lots"], "lots"),
        (["train", "--algo", "sac", "--timesteps", "1k", "--checkpoint-every", "5k"], "5000"),
        (["export", "/no/model.zip", str(w["text"]) + "-exp"], "/no/model.zip"),
        (["export", str(w["empty_zip"]), str(w["text"])], str(w["text"])),
    ]


def test_bad_input_battery(world):
    before = digest(world["ledger"])
    battery = cases(world)
    assert len(battery) >= 40
    for args, offending in battery:
        proc = run_cli(*args, timeout=120)
        assert_one_line_error(proc, 2, offending)
        assert digest(world["ledger"]) == before, args
    assert world["text"].read_text() == "precious notes"
