"""The gate cannot be fooled from inside a controller (issue 11; DESIGN, Trust).

User code runs only in worker processes, one worker included; exit 0 comes only from a
recorded approve; stdout belongs to clearance; signals and hangs end in exit 4 with the
campaign's status recorded and the ledger resumable."""

import json
import os
import signal
import subprocess
import time

import pytest

from clearance._child import box_isolation
from clearance.evidence import Ledger
from tests.cli.helpers import CLEARANCE, assert_decided, assert_one_line_error, run_process

HOSTILE = "tests.hardening.hostile_controllers:Hostile"
BASE = ["validate", "--controller", HOSTILE, "--conditions", "paper", "--max-rollouts", "40", "--allow-no-approval", "--min-rollouts", "10",
        "--quiet"]


def status_of(path):
    with Ledger(path, create=False, readonly=True) as led:
        c = led.campaign()
        return c.status, led.count(c.id)


@pytest.mark.parametrize("mode", ["sys-exit", "os-exit", "keyboard"])
@pytest.mark.parametrize("workers", ["1", "2"])
def test_a_controller_cannot_end_the_gate_with_exit_0(tmp_path, mode, workers):
    """The controller's exit ends only its own process: its rollouts are recorded as errors
    (unsafe), the campaign goes on and rejects."""
    ledger = tmp_path / "l.sqlite"
    proc = run_process(*BASE, "--workers", workers, "--ledger", str(ledger), env={"CLEARANCE_HOSTILE": mode}, timeout=120)
    assert proc.returncode == 1, proc.stderr
    with Ledger(ledger, create=False, readonly=True) as led:
        rows = list(led.rollouts(led.campaign().id))
    assert status_of(ledger)[0] == "decided" and rows
    assert all(r.end_reason == "error" and "controller process ended" in r.error for r in rows)


def test_exit_at_import_is_a_load_error_not_a_pass(tmp_path):
    proc = run_process(*BASE, "--workers", "1", env={"CLEARANCE_HOSTILE": "exit-at-import"}, timeout=120)
    assert_one_line_error(proc, 2, "SystemExit")


def test_controller_output_never_reaches_stdout(tmp_path):
    proc = run_process(*BASE, "--workers", "1", "--json", env={"CLEARANCE_HOSTILE": "print"}, timeout=120)
    assert_decided(proc)
    payload = json.loads(proc.stdout)  # one parseable object, nothing before or after it
    assert payload["trials"] >= 10
    assert "hello from the controller" in proc.stderr and "raw bytes on fd 1" in proc.stderr


@pytest.mark.parametrize("mode", ["sigstop", "hang-ignoring-sigterm"])
def test_a_stuck_single_worker_ends_within_the_stall_timeout(tmp_path, mode):
    ledger = tmp_path / "l.sqlite"
    t0 = time.monotonic()
    proc = run_process(*BASE, "--workers", "1", "--stall-timeout", "3", "--ledger", str(ledger),
                   env={"CLEARANCE_HOSTILE": mode}, timeout=60)
    assert time.monotonic() - t0 < 3 + 15
    if mode == "sigstop" and box_isolation().pid_namespace:
        # The init of a PID namespace ignores a stop it sends itself: the attack changes nothing.
        assert_decided(proc)
        assert status_of(ledger)[0] in ("decided", "undecided")
        return
    assert_one_line_error(proc, 4, "no rollout finished")
    assert status_of(ledger)[0] == "failed"


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_signals_record_interrupted_and_resume(tmp_path, sig):
    ledger = tmp_path / "l.sqlite"
    # 60 rollouts on one worker: ~4 s, long enough to be signalled mid-campaign after 5 rows (the ledger
    # is polled every 0.3 s; 400 took ~40 s a signal of the suite, 120 ~9 s, mostly the resume).
    args = ["validate", "--controller", "tuned-heuristic", "--fixed", "--max-rollouts", "60", "--workers", "1",
            "--quiet", "--ledger", str(ledger)]
    def default_signals():  # as a terminal or CI starts it: a background `make test` ignores SIGINT
        for s in (signal.SIGINT, signal.SIGHUP, signal.SIGTERM):
            signal.signal(s, signal.SIG_DFL)

    proc = subprocess.Popen([CLEARANCE, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "SDL_VIDEODRIVER": "dummy"}, preexec_fn=default_signals)
    deadline, recording = time.monotonic() + 180, False
    while time.monotonic() < deadline and not recording:  # wait until rollouts are being recorded
        time.sleep(0.3)
        try:
            recording = status_of(ledger)[1] >= 5
        except Exception:  # not created yet
            continue
    assert recording, "the campaign never started recording"
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 4, err
    assert "interrupted" in err and "--resume" in err and "Traceback" not in err
    status, rows = status_of(ledger)
    assert status == "interrupted" and rows >= 5
    # No worker outlives the interrupted run.
    ps = subprocess.run(["pgrep", "-f", str(ledger)], capture_output=True, text=True)
    assert ps.stdout.strip() == ""
    done = run_process(*args, "--resume", timeout=300)
    assert_decided(done)
    assert status_of(ledger)[1] == 60


def test_markup_in_names_is_printed_as_text(tmp_path):
    import shutil
    from pathlib import Path

    src = Path(__file__).resolve().parents[2] / "models" / "ppo-1M"
    if not src.exists():
        pytest.skip("the zoo's PPO-1M is not committed")
    dst = tmp_path / "policy"
    shutil.copytree(src, dst)
    meta = json.loads((dst / "policy.json").read_text())
    meta["name"] = "ppo[/] [link=https://example.invalid]x[/link]"
    (dst / "policy.json").write_text(json.dumps(meta))
    proc = run_process("validate", "--controller", str(dst), "--max-rollouts", "30", "--allow-no-approval", "--workers", "1", timeout=120)
    assert proc.returncode == 1, proc.stderr
    assert "ppo[/] [link=https://example.invalid]x[/link]" in proc.stdout.replace("\n", "")


def test_an_ignored_sighup_stays_ignored(tmp_path):
    """`nohup clearance validate … &` must survive the terminal closing."""
    ledger = tmp_path / "l.sqlite"
    args = ["validate", "--controller", "tuned-heuristic", "--fixed", "--max-rollouts", "60", "--workers", "1",
            "--quiet", "--ledger", str(ledger)]
    proc = subprocess.Popen([CLEARANCE, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "SDL_VIDEODRIVER": "dummy"},
                            preexec_fn=lambda: signal.signal(signal.SIGHUP, signal.SIG_IGN))
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        time.sleep(0.3)
        try:
            if status_of(ledger)[1] >= 3:
                break
        except Exception:
            continue
    proc.send_signal(signal.SIGHUP)
    out, err = proc.communicate(timeout=120)
    assert_decided(subprocess.CompletedProcess(proc.args, proc.returncode, out, err))
    assert status_of(ledger) == ("decided", 60) or status_of(ledger)[0] == "undecided"
