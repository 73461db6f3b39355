import os
import pickle
import random
import signal
import sqlite3
import subprocess
import time
import zipfile
from pathlib import Path

import pytest

from clearance.evidence import Ledger
from tests.cli.helpers import CLEARANCE, assert_decided, assert_one_line_error, run_process, run_process_json

ARGS = ["validate", "--controller", "tuned-heuristic", "--conditions", "paper", "--fixed", "--max-rollouts", "48", "--allow-no-approval",
        "--min-rollouts", "10", "--seed", "9", "--workers", "2", "--quiet", "--json"]


def ledger_rows(path):
    with Ledger(path, create=False, readonly=True) as led:
        c = led.campaign()
        return [(r.index, r.seed, r.safe, r.reward, r.length, r.end_reason, r.conditions, r.record, r.flags)
                for r in led.rollouts(c.id)], c.decision


def count_rows(path: Path) -> int:
    if not path.exists():
        return 0
    try:
        conn = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=1)
        n = conn.execute("SELECT COUNT(*) FROM rollouts").fetchone()[0]
        conn.close()
        return n
    except sqlite3.Error:
        return 0


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    path = tmp_path_factory.mktemp("ref") / "ref.sqlite"
    proc = subprocess.run([CLEARANCE, *ARGS, "--ledger", str(path)], capture_output=True, text=True, timeout=300)
    assert_decided(proc)
    return ledger_rows(path)


@pytest.mark.slow
def test_sigkill_at_random_moments_then_resume(reference, tmp_path):
    # 5 trials: kill the whole process group at a moment spread over the campaign (before the first
    # rollout, early, mid-campaign, late, while finishing: after 0 … 47 of its 48 rows, and a seeded
    # jitter), resume until done; the evidence and the decision must equal the uninterrupted run's,
    # with nothing lost or duplicated. (20 random trials took 60–78 s of the suite, 12 took 51 s, 8 39 s.)
    rng = random.Random(20261215)
    for trial, target in enumerate((0, 9, 24, 41, 47)):
        path = tmp_path / f"t{trial}.sqlite"
        proc = subprocess.Popen([CLEARANCE, *ARGS, "--ledger", str(path)], stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True)
        deadline = time.time() + 60
        while time.time() < deadline and proc.poll() is None and count_rows(path) < target:
            time.sleep(0.01)
        time.sleep(rng.uniform(0, 0.05))
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        if not path.exists() or count_rows(path) == 0 and not _has_campaign(path):
            # killed before the campaign was created: start it again, as a user would
            out = subprocess.run([CLEARANCE, *ARGS, "--ledger", str(path)], capture_output=True, text=True, timeout=300)
        else:
            out = subprocess.run([CLEARANCE, *ARGS, "--ledger", str(path), "--resume"], capture_output=True, text=True,
                                 timeout=300)
        assert_decided(out)
        assert ledger_rows(path) == reference, f"trial {trial} (killed at ≥ {target} rows)"


def _has_campaign(path: Path) -> bool:
    try:
        conn = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=1)
        n = conn.execute("SELECT COUNT(*) FROM campaigns").fetchone()[0]
        conn.close()
        return n > 0
    except sqlite3.Error:
        return False


def test_a_dying_worker_stops_cleanly_and_resumes(tmp_path):
    flag = tmp_path / "die"
    flag.write_text("1")
    path = tmp_path / "l.sqlite"
    env = {"CLEARANCE_TEST_DIE_FLAG": str(flag)}
    # The environment (domain code, which runs in the worker) kills it; a controller's death
    # ends only its own process (tests/hardening/test_trust.py).
    args = ["validate", "--controller", "tuned-heuristic", "--domain",
            "tests.hardening.crashing_controllers:lander_dying_in_worker", "--fixed",
            "--max-rollouts", "20", "--allow-no-approval", "--min-rollouts", "5", "--workers", "2", "--quiet", "--ledger", str(path)]
    proc = run_process(*args, env=env, timeout=120)
    assert_one_line_error(proc, 4, "worker", "--resume")
    with Ledger(path, create=False, readonly=True) as led:
        assert led.campaign().status == "failed" and led.campaign().decision is None
    flag.unlink()
    proc = run_process(*args, "--resume", env=env, timeout=120)
    assert_decided(proc)


def test_second_writer_is_refused(tmp_path):
    path = tmp_path / "l.sqlite"
    holder = Ledger(path)
    try:
        proc = run_process("validate", "--controller", "tuned-heuristic", "--max-rollouts", "5", "--allow-no-approval", "--min-rollouts", "5",
                       "--ledger", str(path), "--quiet")
        assert_one_line_error(proc, 2, "expected a ledger no other process is writing")
        # reading while it is held is fine
        assert run_process("ledger", str(path)).returncode == 0
    finally:
        holder.close()


def test_corrupted_ledger_is_reported_not_extended(tmp_path):
    path = tmp_path / "l.sqlite"
    run_process_json("validate", "--controller", "tuned-heuristic", "--max-rollouts", "30", "--allow-no-approval", "--min-rollouts", "30",
             "--fixed", "--ledger", str(path), "--quiet")
    with Ledger(path) as led:
        led.conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    data = bytearray(path.read_bytes())
    for i in range(4096, min(len(data), 12288)):  # scribble over the second and third pages
        data[i] = 0xA5
    path.write_bytes(bytes(data))
    before = path.read_bytes()
    proc = run_process("validate", "--controller", "tuned-heuristic", "--max-rollouts", "30", "--allow-no-approval", "--min-rollouts", "30",
                   "--fixed", "--ledger", str(path), "--resume", "--quiet")
    assert_one_line_error(proc, 2, str(path))
    assert path.read_bytes() == before


class _WritesAFile:
    def __init__(self, target):
        self.target = target

    def __reduce__(self):
        return (open, (self.target, "w"))


def test_untrusted_sb3_zip_runs_no_code(tmp_path):
    pytest.importorskip("stable_baselines3")
    import gymnasium as gym
    from stable_baselines3 import PPO

    good = tmp_path / "good.zip"
    PPO("MlpPolicy", gym.make("LunarLander-v3", continuous=True), n_steps=64, device="cpu").save(good)
    marker = tmp_path / "pwned"
    evil_pickle = pickle.dumps(_WritesAFile(str(marker)))
    # 1) the data JSON carries a pickled object that would create a file when unpickled
    import base64
    import json

    evil = tmp_path / "evil.zip"
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(evil, "w") as dst:
        for item in src.namelist():
            payload = src.read(item)
            if item == "data":
                data = json.loads(payload)
                data["policy_class"][":serialized:"] = base64.b64encode(evil_pickle).decode()
                data["evil"] = {":type:": "<class 'object'>", ":serialized:": base64.b64encode(evil_pickle).decode()}
                payload = json.dumps(data).encode()
            dst.writestr(item, payload)
    # 2) the weights file itself is a pickle that would create the file
    evil_weights = tmp_path / "evil_weights.zip"
    with zipfile.ZipFile(good) as src, zipfile.ZipFile(evil_weights, "w") as dst:
        for item in src.namelist():
            dst.writestr(item, evil_pickle if item == "policy.pth" else src.read(item))
    # (proof that the payload is live: unpickling it does create the file)
    pickle.loads(evil_pickle).close()
    assert marker.exists()
    marker.unlink()

    proc = run_process("validate", "--controller", f"sb3:{evil}", "--max-rollouts", "5", "--allow-no-approval", "--min-rollouts", "5", "--quiet")
    assert_decided(proc)  # loads from weights and readable JSON only
    assert not marker.exists()
    proc = run_process("validate", "--controller", f"sb3:{evil_weights}", "--max-rollouts", "5", "--allow-no-approval", "--min-rollouts", "5")
    assert_one_line_error(proc, 2, "weights_only=True")
    assert not marker.exists()


def test_exported_format_never_unpickles(tmp_path):
    import numpy as np

    d = tmp_path / "p"
    d.mkdir()
    (d / "policy.json").write_text('{"format": "clearance-mlp", "version": 1, "layers": [{"weight": "w0", '
                                   '"bias": "b0", "activation": "tanh"}], "output": "clip", "action_low": [-1, -1], '
                                   '"action_high": [1, 1]}')
    np.save(d / "tmp.npy", np.array([_WritesAFile(str(tmp_path / "pwned"))], dtype=object), allow_pickle=True)
    with zipfile.ZipFile(d / "policy.npz", "w") as z:
        z.write(d / "tmp.npy", "w0.npy")
        z.write(d / "tmp.npy", "b0.npy")
    proc = run_process("validate", "--controller", str(d), "--max-rollouts", "5", "--allow-no-approval", "--min-rollouts", "5")
    assert_one_line_error(proc, 2, "without pickled objects")
    assert not (tmp_path / "pwned").exists()


def test_killing_only_the_parent_leaves_no_orphans_and_resumes(reference, tmp_path):
    path = tmp_path / "p.sqlite"
    proc = subprocess.Popen([CLEARANCE, *ARGS, "--ledger", str(path)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    while time.time() < deadline and count_rows(path) < 10 and proc.poll() is None:
        time.sleep(0.02)
    children = _children(proc.pid)
    assert children, "the campaign should be running its worker processes"
    os.kill(proc.pid, signal.SIGKILL)  # the parent only: its workers must not live on
    proc.wait()
    time.sleep(0.5)
    assert [c for c in children if Path(f"/proc/{c}").exists() and _state(c) != "Z"] == []
    out = subprocess.run([CLEARANCE, *ARGS, "--ledger", str(path), "--resume"], capture_output=True, text=True,
                         timeout=300)
    assert_decided(out)
    assert ledger_rows(path) == reference


def _children(pid: int) -> list[int]:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2]
    except OSError:
        return "gone"


def test_a_hung_worker_stops_the_campaign_instead_of_hanging_it(tmp_path):
    path = tmp_path / "h.sqlite"
    t0 = time.time()
    proc = run_process("validate", "--controller", "tests.hardening.crashing_controllers:HangsInWorker", "--fixed",
                   "--max-rollouts", "20", "--allow-no-approval", "--min-rollouts", "5", "--workers", "2", "--quiet", "--ledger", str(path),
                   "--stall-timeout", "3", env={"CLEARANCE_TEST_PARENT": "-1"}, timeout=120)
    assert_one_line_error(proc, 4, "no rollout finished for", "--resume")
    assert time.time() - t0 < 60
    with Ledger(path, create=False, readonly=True) as led:
        assert led.campaign().status == "failed"


def test_a_worker_that_writes_a_pickle_on_its_pipe_runs_nothing_in_the_deciding_process(tmp_path):
    # The result pipe carried pickles: a domain's code in the worker could run code in the deciding
    # process (an os._exit(0) there is the gate's exit 0). Now it carries JSON, checked.
    marker = tmp_path / "unpickled"
    proc = run_process("validate", "--domain", "tests.domains.bad_domains:pickles_into_its_pipes", "--controller",
                       "zero", "--max-rollouts", "6", "--allow-no-approval", "--min-rollouts", "6", "--fixed",
                       "--workers", "2", "--quiet", env={"CLEARANCE_TEST_MARKER": str(marker)})
    assert proc.returncode == 4, (proc.returncode, proc.stderr)
    assert "broke the result protocol" in proc.stderr and not marker.exists()
