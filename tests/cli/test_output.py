"""What the CLI writes: the exit code survives the pipe (a reader that stops reading, ``| head -1``, never
changes a decision's exit code, on stdout or on stderr: these run the real process, the pipe is the point),
and tables are not cut without a terminal."""

from __future__ import annotations

import os
import subprocess

import pytest

from tests.cli.helpers import CLEARANCE

# Verdicts on the calibration domain (instant Bernoulli rollouts): what is tested is the pipe, not the
# simulation; seed 1 approves at p = 0.99 within 60 rollouts, p = 0.90 rejects at N_min.
VALIDATE_APPROVE = ["validate", "--domain", "calibration", "--controller", "candidate-1", "--conditions", "p0.99",
                    "--max-rollouts", "60", "--seed", "1", "--workers", "1"]
VALIDATE_REJECT = ["validate", "--domain", "calibration", "--controller", "candidate-1", "--conditions", "p0.90",
                   "--max-rollouts", "60", "--workers", "1"]
POSTERIOR_APPROVE = ["posterior", "--successes", "100", "--trials", "100"]
POSTERIOR_REJECT = ["posterior", "--successes", "50", "--trials", "100"]
SELECT = ["select", "candidate-1", "candidate-2", "--domain", "calibration", "--conditions", "p0.99",
          "--max-rollouts", "200", "--workers", "1"]


def run_into_closed_pipe(argv: list[str], stream: str = "stdout") -> subprocess.CompletedProcess:
    """``argv`` with ``stream`` a pipe whose reader has already gone: every write meets EPIPE."""
    read, write = os.pipe()
    os.close(read)
    try:
        pipes = {"stdout": write, "stderr": subprocess.DEVNULL} if stream == "stdout" else \
            {"stdout": subprocess.DEVNULL, "stderr": write}
        env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "CLEARANCE_PROGRESS_SECONDS": "0"}
        return subprocess.run([CLEARANCE, *argv], timeout=300, env=env, **pipes)
    finally:
        os.close(write)


def head_1(argv: list[str]) -> tuple[int, str]:
    """``clearance ARGV | head -1`` in bash, with clearance's own exit status."""
    import shlex

    line = f"{shlex.quote(CLEARANCE)} {' '.join(map(shlex.quote, argv))} | head -1; exit ${{PIPESTATUS[0]}}"
    proc = subprocess.run(["bash", "-c", line], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "SDL_VIDEODRIVER": "dummy"})
    return proc.returncode, proc.stdout


@pytest.mark.parametrize(("argv", "code"), [(VALIDATE_APPROVE, 0), (VALIDATE_REJECT, 1), (POSTERIOR_APPROVE, 0),
                                            (POSTERIOR_REJECT, 1)])
def test_a_closed_stdout_keeps_the_decisions_exit_code(argv, code):
    assert run_into_closed_pipe(argv).returncode == code
    assert run_into_closed_pipe([*argv, "--json"]).returncode == code


def test_a_closed_stderr_keeps_the_decisions_exit_code():
    assert run_into_closed_pipe(VALIDATE_APPROVE, "stderr").returncode == 0


def test_head_1_shows_the_verdict_and_keeps_the_code():
    code, first = head_1(["-q", *VALIDATE_APPROVE])
    assert code == 0 and first.startswith("APPROVE"), (code, first)
    code, first = head_1(POSTERIOR_REJECT)
    assert code == 1, (code, first)


def test_select_through_a_closed_pipe_keeps_its_code():
    open_code = subprocess.run([CLEARANCE, *SELECT], capture_output=True, timeout=300).returncode
    assert open_code in (0, 1, 3)
    assert run_into_closed_pipe(SELECT).returncode == open_code


def test_tables_are_not_cut_without_a_terminal(capsys, monkeypatch):
    # rich cut them at 80 columns in a CI log (`expert-heuris…`); COLUMNS still sets a width.
    from clearance.cli import main

    monkeypatch.delenv("COLUMNS", raising=False)
    assert main(["domains"]) == 0
    out = capsys.readouterr().out
    assert "lunar-lander-discrete" in out and "expert-heuristic-2" in out and "heuris…" not in out
    monkeypatch.setenv("COLUMNS", "80")
    assert main(["domains"]) == 0
    assert max(len(line) for line in capsys.readouterr().out.splitlines()) <= 80


def test_the_verdicts_headline_names_domain_conditions_and_spec(capsys, tmp_path):
    # The same model can be approved on one domain and rejected on another: the first line says which.
    from clearance.cli import main

    argv = ["validate", "--controller", "tuned-heuristic", "--conditions", "nominal", "--workers", "1", "-q"]
    summary = tmp_path / "summary.md"
    assert main([*argv, "--summary-md", str(summary)]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith("APPROVE  tuned-heuristic on lunar-lander under nominal, spec paper ("), first
    assert "lunar-lander under `nominal`, spec `paper`" in summary.read_text()
    assert main([*argv, "--p0", "0.9"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert "spec paper, rule p0 = 0.9, τ_A = 0.95" in first, first


def test_a_zoo_run_is_named_as_rl_zoo_names_it_and_compare_shows_every_campaign(tmp_path, capsys):
    # Five agents all printed as `LunarLanderContinuous-v2_1`; `compare LEDGER` showed only its last campaign.
    import json
    from pathlib import Path

    from clearance.cli import main

    run = Path(__file__).resolve().parents[1] / "fixtures" / "checkpoints" / "rl-zoo" / "ppo" / "LunarLanderContinuous-v3_1"
    ledger = tmp_path / "l.sqlite"
    common = ["--max-rollouts", "6", "--min-rollouts", "6", "--fixed", "--allow-no-approval", "--workers", "1", "-q",
              "--ledger", str(ledger)]
    assert main(["validate", "--controller", str(run), *common]) == 3
    assert capsys.readouterr().out.startswith("INCONCLUSIVE (continue)  ppo/LunarLanderContinuous-v3_1 on lunar-lander")
    assert main(["validate", "--controller", "tuned-heuristic", *common]) == 3
    capsys.readouterr()
    assert main(["compare", str(ledger), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["campaigns"]
    assert sorted(r["controller"] for r in rows) == ["ppo/LunarLanderContinuous-v3_1", "tuned-heuristic"]
    assert main(["compare", f"{ledger}:1", "--json"]) == 0
    assert [r["controller"] for r in json.loads(capsys.readouterr().out)["campaigns"]] == \
        ["ppo/LunarLanderContinuous-v3_1"]


def test_warnings_off_a_terminal_carry_no_colour_codes(monkeypatch):
    """Gymnasium colours its warnings; in a CI log they are text (issue 33, item 8)."""
    import warnings

    from clearance.cli.output import plain_warnings

    monkeypatch.setattr(warnings, "formatwarning", warnings.formatwarning)
    plain_warnings()
    once = warnings.formatwarning
    plain_warnings()  # once a process, however often main() runs
    assert warnings.formatwarning is once
    text = warnings.formatwarning("\x1b[33mWARN: the env\x1b[0m", UserWarning, "x.py", 1)
    assert "\x1b" not in text and "WARN: the env" in text


def test_one_quiet_option_wherever_it_is_written():
    """``-q`` before or after the command is one option with one meaning (issue 32)."""
    from clearance.cli import build_parser

    parser = build_parser()
    for argv in (["-q", "validate", "--controller", "x"], ["validate", "--controller", "x", "-q"],
                 ["falsify", "--controller", "x", "--quiet"]):
        args = parser.parse_args(argv)
        assert args.verbosity == -1 and not hasattr(args, "quiet"), argv
    assert parser.parse_args(["validate", "--controller", "x"]).verbosity == 0


def test_every_parameter_of_the_paper_rule_is_a_rule_option():
    """The options' defaults are read from ``BayesianRule`` (not repeated); a parameter added to
    the rule needs its option."""
    from clearance.cli.common import RULE_OPTIONS
    from clearance.stats import BayesianRule

    assert set(RULE_OPTIONS) == set(BayesianRule().describe()) - {"rule"}
