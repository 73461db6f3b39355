"""User code runs in a controller process that sees observations and returns actions only
(issue 25, item 1; DESIGN, Processes): it cannot patch the judge or the simulator, forge a
result, or take the worker's memory or time."""

import json

import pytest

from clearance.evidence import Ledger
from tests.cli.helpers import assert_decided, run_process

RUN = ["validate", "--conditions", "paper", "--max-rollouts", "12", "--allow-no-approval", "--min-rollouts", "12", "--fixed", "--json",
       "--quiet", "--workers", "1"]


def _run(controller, *extra, mode=""):
    proc = run_process(*RUN, "--controller", controller, *extra, env={"CLEARANCE_HOSTILE": mode}, timeout=180)
    assert_decided(proc)
    return proc


def _verdict(controller, *extra, mode=""):
    out = json.loads(_run(controller, *extra, mode=mode).stdout)
    return out["successes"], out["failures"], out["mean_reward"], out["end_reasons"]


@pytest.fixture(scope="module")
def honest():
    return _verdict("tuned-heuristic")


def test_a_controller_that_patches_the_judge_at_import_is_judged_as_it_lands(honest):
    # SafetySpec.evaluate replaced by "always safe" and the simulator's outcome() by a raise,
    # at import: in the worker, that would approve every rollout (or error every one).
    assert _verdict("tests.hardening.hostile_controllers:Hostile", mode="patch-judge") == honest


def test_a_controller_cannot_write_results_to_the_worker(honest):
    # Every descriptor it might have inherited is closed before its code runs: it has its
    # standard streams, its own channel to the worker and whatever it opened itself (the listing).
    proc = _run("tests.hardening.hostile_controllers:Forger")
    out = json.loads(proc.stdout)
    assert (out["successes"], out["failures"], out["mean_reward"], out["end_reasons"]) == honest
    seen = {line for line in proc.stderr.splitlines() if line.startswith("forger sees")}
    assert seen and all(len(eval(line.partition("descriptors ")[2])) <= 5 for line in seen), seen


def _errors_of(tmp_path, flag, value, mode):
    ledger = tmp_path / "l.sqlite"
    proc = run_process(*RUN, "--controller", "tests.hardening.hostile_controllers:Greedy", flag, value,
                   "--ledger", str(ledger), env={"CLEARANCE_HOSTILE": mode}, timeout=180)
    assert proc.returncode == 1, proc.stderr  # the errored rollouts count unsafe: reject
    with Ledger(ledger, create=False, readonly=True) as led:
        return [r.error for r in led.rollouts(led.campaign().id) if r.end_reason == "error"]


def test_a_controller_that_allocates_8_gib_fails_as_the_controllers_error(tmp_path):
    errors = _errors_of(tmp_path, "--controller-memory", "1", "memory")
    assert errors and all("MemoryError" in e for e in errors)


def test_a_controller_that_loops_forever_is_killed_after_its_call_timeout(tmp_path):
    errors = _errors_of(tmp_path, "--controller-timeout", "1", "loop")
    assert errors and all("did not answer within 1 s" in e for e in errors)


def test_an_honest_controller_runs_under_a_users_address_space_limit(tmp_path):
    """``ulimit -v`` (3 GB here) below what --controller-memory would add: the controller process
    keeps the user's limit instead of failing to raise it (it cannot, as an ordinary user or in
    its box: exit 4 before)."""
    import os
    import resource
    import subprocess

    from tests.cli.helpers import BASE_ENV, CLEARANCE

    (tmp_path / "honest.py").write_text("import numpy as np\ndef policy(obs):\n    return np.zeros((len(obs), 2))\n")

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (3 * 10**9, 3 * 10**9))

    proc = subprocess.run([CLEARANCE, "validate", "--controller", "honest:policy", "--max-rollouts", "3",
                           "--min-rollouts", "3", "--allow-no-approval", "--workers", "1", "-q"],
                          capture_output=True, text=True, timeout=120, preexec_fn=limit,
                          env={**os.environ, **BASE_ENV, "PYTHONPATH": str(tmp_path)})
    assert proc.returncode == 1 and proc.stdout.startswith("REJECT"), proc.stderr
