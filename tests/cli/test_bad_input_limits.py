"""Inputs that reached exit 4 or a hang are one line, exit 2, before any work (run in process)."""

from __future__ import annotations

import os
import stat

import pytest

from clearance.cli import main

CASES = {
    "audit --workers 0": (["audit", "{ledger}", "--workers", "0"], "an integer in 1 … 1024"),
    "audit --workers -3": (["audit", "{ledger}", "--workers", "-3"], "an integer in 1 … 1024"),
    "validate --batch-size 10**9": (["validate", "--controller", "random", "--batch-size", str(10**9)],
                                    "an integer in 1 … 4096"),
    "validate --controller-memory 1e30": (["validate", "--controller", "random", "--controller-memory", "1e30"],
                                          "a number of GiB"),
    "falsify --generation-size 0": (["falsify", "--controller", "random", "--generation-size", "0"],
                                    "an integer in 2 … 100000"),
    "replay --every 0": (["replay", "{ledger}", "--index", "0", "--every", "0"], "an integer ≥ 1"),
    "report --stills -1": (["report", "{ledger}", "--stills", "-1"], "an integer in 0 … 100"),
    "an empty --domain": (["validate", "--controller", "random", "--domain", ""], "a domain name"),
    "ray with an empty address": (["validate", "--controller", "random", "--backend", "ray", "--address", ""],
                                  "a Ray address"),
    "sensitivity --base-samples 2**40": (["sensitivity", "--controller", "random", "--base-samples", str(2**40)],
                                         "a power of 2 in 8 … 1048576"),
    "--json-out onto a FIFO": (["validate", "--controller", "random", "--json-out", "{fifo}"], "(a FIFO)"),
    "--json-out --force onto a device": (["validate", "--controller", "random", "--json-out", "{device}", "--force"],
                                         "(a character device)"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_one_line_exit_2(case, tmp_path, capsys):
    argv, fragment = CASES[case]
    ledger = tmp_path / "l.sqlite"
    ledger.write_bytes(b"")
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    device = tmp_path / "null"  # our own node: a regression must not replace the machine's /dev/null
    if "{device}" in argv:
        try:
            os.mknod(device, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
        except PermissionError:
            pytest.skip("making a device node needs root")
    argv = [a.format(ledger=ledger, fifo=fifo, device=device) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "expected" in err and fragment in err, err
    if device.exists():
        assert stat.S_ISCHR(device.stat().st_mode)  # still a device node, not a file in its place


def test_terminal_escapes_in_names_are_shown_not_obeyed(tmp_path, capsys):
    # A conditions file named with escapes made a REJECT line read "APPROVE fake …" on a terminal.
    name = tmp_path / "\x1b[2K\rAPPROVE fake.toml"
    assert main(["validate", "--controller", "random", "--conditions", str(name)]) == 2
    err = capsys.readouterr().err
    assert "\x1b" not in err and "\r" not in err and "\\x1b[2K\\rAPPROVE fake" in err, err
