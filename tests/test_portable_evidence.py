"""Evidence is portable across CPUs (issue 25, item 6): the numpy forward pass gives the same
bits at every SIMD level and with every BLAS kernel, a campaign audits clean in a process
limited to the x86-64 baseline, and the ledger records the machine so that an audit
difference says whether the machines differ."""

import functools
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from clearance.evidence import Ledger
from tests.cli.helpers import assert_decided, run_cli

FIX = Path(__file__).resolve().parent / "fixtures" / "checkpoints"
#: The x86-64 baseline for numpy's dispatch, and OpenBLAS's oldest kernel set.
BASELINE = {"NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR", "OPENBLAS_CORETYPE": "Prescott"}

_FORWARD = """
import sys, numpy as np
from clearance.domains import get_domain
from clearance.policies.loader import load_controller_here, numpy_forward
from clearance.policies.mlp import MLPPolicy
rng = np.random.default_rng(0)
obs = rng.normal(0, 2, (4096, 8)).astype(np.float32)
d = get_domain()
nets = [load_controller_here(f"sb3:{p}", d).controller for p in sys.argv[2:]]
sizes = [8, 400, 300, 2]
wide = MLPPolicy([(rng.normal(0, 1 / np.sqrt(i), (o, i)).astype(np.float32), np.zeros(o, np.float32),
                   "relu" if k < 2 else "identity") for k, (i, o) in enumerate(zip(sizes[:-1], sizes[1:]))],
                 "tanh_scale", -np.ones(2), np.ones(2))
for forward in sys.argv[1].split(","):  # each forward's actions, one equal-sized block after another
    out = []
    for net in nets + [wide]:
        numpy_forward(net).set_forward(forward)
        out.append(np.concatenate([net.act(obs[i:i + 16]) for i in range(0, len(obs), 16)]))
    sys.stdout.buffer.write(np.concatenate(out).tobytes())
"""
FORWARDS = ("portable-1", "einsum-1")

NETS = [str(FIX / n) for n in ("ppo-tanh.zip", "a2c-elu.zip", "ppo-silu.zip", "sac-gsde.zip")]


@functools.cache
def _all_forward_bits(baseline: bool) -> dict[str, bytes]:
    """Every forward's actions on the same observations, in one process here or at the baseline."""
    run_env = {**os.environ, **(BASELINE if baseline else {})}
    proc = subprocess.run([sys.executable, "-c", _FORWARD, ",".join(FORWARDS), *NETS], capture_output=True,
                          env=run_env, timeout=300)
    assert proc.returncode == 0, proc.stderr.decode()[-2000:]
    size = len(proc.stdout) // len(FORWARDS)
    assert size > 0 and size * len(FORWARDS) == len(proc.stdout)
    return {f: proc.stdout[k * size:(k + 1) * size] for k, f in enumerate(FORWARDS)}


def _forward_bits(forward, env=None):
    return _all_forward_bits(env is not None)[forward]


def _has_avx2():
    from clearance._machine import simd_level

    return "X86_V3" in simd_level()


def test_the_forward_pass_has_the_same_bits_at_the_x86_64_baseline():
    here, baseline = _forward_bits("portable-1"), _forward_bits("portable-1", BASELINE)
    assert len(here) > 0 and here == baseline


@pytest.mark.skipif(not _has_avx2(), reason="a CPU without AVX2 runs the baseline already")
def test_the_legacy_forward_pass_does_not_and_so_this_test_could_fail():
    assert _forward_bits("einsum-1") != _forward_bits("einsum-1", BASELINE)


def test_a_campaign_audits_clean_in_a_baseline_process_and_records_its_machine(tmp_path):
    ledger = tmp_path / "l.sqlite"
    proc = run_cli("validate", "--controller", f"sb3:{FIX / 'ppo-tanh.zip'}", "--conditions", "paper", "--fixed",
                   "--max-rollouts", "16", "--allow-no-approval", "--seed", "3", "--ledger", str(ledger), "--quiet", timeout=300)
    assert_decided(proc)
    audit = run_cli("audit", str(ledger), "--all", "--json", env=BASELINE, timeout=300)
    assert audit.returncode == 0 and json.loads(audit.stdout)["clean"], audit.stdout + audit.stderr
    with Ledger(ledger, create=False, readonly=True) as led:
        campaign = led.campaign()
    assert campaign.controller["forward"] == "portable-1"
    assert "numpy SIMD" in campaign.versions["machine"]


def test_an_audit_difference_says_whether_the_machines_differ(tmp_path):
    from clearance._machine import library_versions
    from clearance.audit import machine_note

    here = library_versions()
    assert "not a portability gap" in machine_note(here) and "batch" not in machine_note(here, "sb3")
    assert "rows depend on their batch" in machine_note(here, "module")
    other = {**here, "machine": "another CPU; x86_64; numpy SIMD X86_V2; openblas (Prescott)"}
    assert "machine: recorded 'another CPU" in machine_note(other)
    assert "recorded no machine" in machine_note({k: v for k, v in here.items() if k != "machine"} | {"numpy": "1"})


def test_a_batch_coupled_user_controller_audits_with_the_reason(tmp_path):
    """User code whose rows depend on their batch (torch on the whole batch, here openly) is
    recorded as it ran; an audit in another batch layout differs, and says why that may be."""
    ledger = tmp_path / "l.sqlite"
    source = "tests.policies.user_controllers:BatchCoupled"
    proc = run_cli("validate", "--controller", source, "--fixed", "--max-rollouts", "6", "--allow-no-approval", "--ledger", str(ledger),
                   "--workers", "2", "--batch-size", "3", "--quiet", timeout=300)
    assert_decided(proc)
    audit = run_cli("audit", str(ledger), "--all", "--controller", source, "--workers", "1", timeout=300)
    assert "AUDIT FAILED" in audit.stdout, audit.stdout + audit.stderr
    assert "rows depend on their batch" in " ".join(audit.stdout.split())
