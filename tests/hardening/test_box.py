"""The box (issue 34, item 1): user code cannot reach the deciding process, its worker, the
user's files, the package, the ledger key or outlive the gate — case by case, at import (the
probe child and each controller process) and at a call, as the threat model in
docs/threat-model.md lists them."""

import glob
import json
import os
import re
import signal
import time
from pathlib import Path

import pytest

from clearance import _box
from clearance._child import box_isolation, make_scratch, remove_scratch
from tests.cli.helpers import assert_decided, run_cli, run_process

HERE = Path(__file__).parent
WHOLE = box_isolation().complete
needs_box = pytest.mark.skipif(not WHOLE, reason=f"this kernel gives only part of the box: {box_isolation().describe()}")


def _attack(tmp_path, when, daemon=""):
    from clearance.evidence.keys import load_key

    load_key()  # the user's key exists (the box must hide it, not merely find none)
    from clearance.evidence.signing import generate_keys, signing_key_path

    if not signing_key_path().exists():  # and so does the key that signs verdicts
        generate_keys(signing_key_path())
    target = tmp_path / "users-file"
    target.write_text("the user's\n")
    env = {"PYTHONPATH": str(HERE), "CLEARANCE_ATTACK": when, "CLEARANCE_ATTACK_FILE": str(target),
           "CLEARANCE_ATTACK_DAEMON": daemon, "CLEARANCE_ATTACK_PID": str(os.getpid())}
    r = run_process(*["validate", "--controller", "box_attackers:policy", "--max-rollouts", "2", "--min-rollouts", "1",
                     "--allow-no-approval", "--workers", "1", "--ledger", str(tmp_path / "l.db")], env=env, timeout=120)
    found = re.search(r"box: (\{.*?\})", r.stderr)
    assert r.returncode == 2 and found, r.stderr
    return json.loads(found.group(1)), target


def _alive(name):
    for comm in glob.glob("/proc/[0-9]*/comm"):
        try:
            if Path(comm).read_text().strip() == name:
                state = Path(comm).with_name("stat").read_text().rsplit(")", 1)[1].split()[0]
                if state != "Z":  # a zombie is dead (this machine's init may reap late)
                    return True
        except OSError:
            pass
    return False


def in_child(body, scratch=None):
    """``body()`` in a forked child (entering the box first when ``scratch`` is given); the text it
    returns. The child never returns into pytest: whatever happens, it ends with ``os._exit``."""
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(read_end)
        try:
            if scratch is not None:
                _box.enter(scratch)
            os.write(write_end, str(body()).encode())
        finally:
            os._exit(0)
    os.close(write_end)
    os.waitpid(pid, 0)
    out = b""
    while chunk := os.read(read_end, 65536):
        out += chunk
    os.close(read_end)
    return out.decode()


@needs_box
@pytest.mark.parametrize("when", ["import", "act"])
def test_user_code_reaches_nothing_outside_its_box(tmp_path, when):
    found, target = _attack(tmp_path, when)
    # In its PID namespace it sees no other process: not its worker, not the deciding process, not
    # this test (whose number it was given names nothing there) ...
    assert found.pop("others_visible") == "0", found
    assert not [k for k in found if k.startswith("ptrace")], found
    assert found.pop("outside_ptrace") in ("no", "errno 3") and found.pop("outside_signal") in ("no", "errno 3"), found
    for key, got in found.items():  # ... and reaches no file but its scratch
        expected = {"key": "hidden", "signing_key": "hidden", "key_memory": "zeroed", "scratch": "writable"}.get(key, "no")
        assert got == expected, (key, found)
    assert target.read_text() == "the user's\n"


@needs_box
def test_a_daemon_it_leaves_ends_with_it(tmp_path):
    name = f"clrd{os.getpid() % 100000}"
    t0 = time.monotonic()
    found, target = _attack(tmp_path, "act", daemon=name)
    assert found["daemon"] == "left"
    assert time.monotonic() - t0 < 25  # the daemon would live 30 s: the gate did not wait for it to end
    assert not _alive(name)  # ended with its controller process, not by itself
    assert target.read_text() == "the user's\n"


def test_the_campaign_records_its_box(tmp_path):
    from clearance.evidence.ledger import Ledger

    r = run_cli(*["validate", "--controller", "tuned-heuristic", "--max-rollouts", "2", "--min-rollouts", "1",
                 "--allow-no-approval", "--ledger", str(tmp_path / "l.db"), "--json"])
    assert_decided(r)
    ledger = Ledger(str(tmp_path / "l.db"), create=False)
    try:
        assert ledger.campaigns()[0].versions["isolation"] == box_isolation().describe()
    finally:
        ledger.close()


@pytest.mark.parametrize("command", [["validate", "--max-rollouts", "93"], ["falsify", "--budget", "8"],
                                     ["estimate", "--budget", "8"]])
def test_require_isolation_refuses_a_partial_box(tmp_path, monkeypatch, command):
    """Every command that runs rollouts takes ``--require-isolation`` (the searches run user code too)."""
    import clearance._child as child

    partial = _box.Isolation(False, 0, False, True, False, ("namespaces (EPERM: a container refuses unshare)",))
    monkeypatch.setattr(child, "_ISOLATION", partial)
    r = run_cli(*[command[0], "--controller", "tuned-heuristic", "--require-isolation", *command[1:]])
    assert r.returncode == 2
    assert "--require-isolation" in r.stderr and "a container refuses unshare" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_a_partial_box_is_said_once_before_user_code_runs(tmp_path, monkeypatch):
    import clearance._child as child

    partial = _box.Isolation(True, 0, False, True, True, ("landlock (not enabled in this kernel)",))
    monkeypatch.setattr(child, "_ISOLATION", partial)
    (tmp_path / "honest.py").write_text("import numpy as np\ndef policy(obs):\n    return np.zeros((len(obs), 2))\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    r = run_cli(*["validate", "--controller", "honest:policy", "--max-rollouts", "2", "--min-rollouts", "1",
                 "--allow-no-approval", "--workers", "1"])
    assert r.stderr.count("partial box") == 1 and "landlock (not enabled" in r.stderr, r.stderr


def test_without_landlocks_signal_scope_seccomp_keeps_signals_in_the_group():
    """The fallback filter (kernels before Landlock ABI 6): a boxed process may signal itself
    and its own group, nothing else."""
    if box_isolation().missing and not box_isolation().seccomp:
        pytest.skip("no seccomp here")
    def body():
        os.setpgid(0, 0)
        installed = "1" if _box._seccomp(filter_signals=True, missing=[]) else "0"
        results = []
        for target in (os.getppid(), 1, os.getpid(), 0, -os.getpid()):
            try:
                os.kill(target, 0)
                results.append("ok")
            except OSError as exc:
                results.append(str(exc.errno))
        return installed + ",".join(results)

    out = in_child(body)
    assert out == "1" + "1,1,ok,ok,ok"


def test_a_box_keeps_its_scratch_writable_and_the_rest_read_only(tmp_path):
    if box_isolation().landlock_abi < 1:
        pytest.skip("no Landlock here")
    scratch = make_scratch()

    def body():
        codes = []
        for path in (os.path.join(scratch, "f"), str(tmp_path / "f"), "/dev/null"):
            try:
                with open(path, "w") as fh:
                    fh.write("x")
                codes.append("w")
            except OSError as exc:
                codes.append(str(exc.errno))
        codes.append(os.environ["TMPDIR"] == scratch and "tmp" or "?")
        return ",".join(codes)

    out = in_child(body, scratch)
    remove_scratch(scratch)
    assert out == "w,13,w,tmp"
    assert not Path(scratch).exists()


def test_a_boxed_process_keeps_what_an_honest_controller_needs():
    """Threads, a subprocess, fork and wait, its own signals: an honest controller lives in it."""
    scratch = make_scratch()

    def body():
        import subprocess
        import threading

        t = threading.Thread(target=lambda: None)
        t.start()
        t.join()
        out = subprocess.run(["echo", "ok"], capture_output=True, text=True).stdout.strip()
        child = os.fork()
        if child == 0:
            os._exit(7)
        _, status = os.waitpid(child, 0)
        signal.signal(signal.SIGUSR1, lambda *a: None)
        os.kill(os.getpid(), signal.SIGUSR1)
        return f"{out},{os.waitstatus_to_exitcode(status)}"

    got = in_child(body, scratch)
    remove_scratch(scratch)
    assert got == "ok,7"


def test_require_isolation_on_ray_checks_each_nodes_box():
    """On Ray the box is each node's: --require-isolation hands the check to the backend, which
    refuses a chunk from a node whose box is partial (``tests/rollout/test_ray_backend.py``)."""
    from clearance.campaign import check_isolation

    class Ray:
        name = "ray"
        require_isolation = False

    backend = Ray()
    check_isolation(backend)
    assert backend.require_isolation


def test_where_the_kernel_refuses_namespaces_the_other_layers_still_hold(tmp_path):
    """A container that refuses unshare (Docker's default seccomp profile): the box says the
    namespaces and the key's hiding are missing, and Landlock and seccomp still hold."""
    from clearance.evidence.keys import load_key

    load_key()
    if box_isolation().landlock_abi < 1 or not box_isolation().seccomp:
        pytest.skip("no Landlock or seccomp here")
    scratch = make_scratch()

    def body():
        _box._c().unshare = lambda flags: -1  # what a container's seccomp profile answers
        got = _box.enter(scratch)
        try:
            open(tmp_path / "f", "w").close()
            wrote = "wrote"
        except OSError:
            wrote = "denied"
        return json.dumps({**got.to_json(), "wrote": wrote, "setsid": _setsid()})

    got = json.loads(in_child(body))
    remove_scratch(scratch)
    assert got["namespaces"] is False and got["secrets_hidden"] is False
    assert any(m.startswith("namespaces") for m in got["missing"])
    assert got["landlock_abi"] >= 1 and got["seccomp"] is True
    assert got["wrote"] == "denied" and got["setsid"] == "denied"
    assert not _box.Isolation.from_json(got).complete


def _setsid():
    try:
        os.setsid()
        return "allowed"
    except OSError:
        return "denied"
