"""The README's "After approval" commands, run as written (with a field stream that degrades and
real trials that agree with the simulation), each judged by what it should say."""

import json
import os
import shlex
from pathlib import Path

from tests.cli.helpers import run_cli

ROOT = Path(__file__).resolve().parents[1]
MARKER = "<!-- after-approval: run by tests/test_after_approval.py -->"


def _commands() -> list[list[str]]:
    text = (ROOT / "README.md").read_text()
    block = text[text.index(MARKER):].split("```")[1]
    lines = [line.split("  #")[0].strip() for line in block.strip().splitlines()]
    return [[os.path.expanduser(w) for w in shlex.split(line)][1:] for line in lines if line]


def test_the_readme_after_approval_commands_give_their_verdicts(tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.delenv("XDG_CONFIG_HOME", raising=False)
    monkeypatch.delenv("CLEARANCE_SIGNING_KEY", raising=False)  # keygen's default place, as a user meets it
    # The field: the approved checkpoint degrading to one unsafe landing in three; the real trials agree.
    (tmp_path / "field.jsonl").write_text("".join(json.dumps({"safe": i % 3 != 0}) + "\n" for i in range(300)))
    (tmp_path / "real.jsonl").write_text("".join(json.dumps({"safe": True}) + "\n" for _ in range(60)))
    commands = _commands()
    assert [c[0] for c in commands] == ["validate", "monitor", "validate", "keygen", "attest", "verify"]
    expected = [0, 1, 0, 0, 0, 0]
    for argv, code in zip(commands, expected):
        proc = run_cli(*argv, cwd=str(tmp_path))
        assert proc.returncode == code, (argv, proc.stdout[-2000:], proc.stderr)
        if argv[0] == "monitor":
            assert "ALARM at episode" in proc.stdout
        if "--real-outcomes" in argv:
            assert "REAL APPROVE" in proc.stdout
        if argv[0] == "verify":
            assert "VERIFIED  APPROVE of BC-EXPERT2-PPO-250k" in proc.stdout and "2 files match" in proc.stdout
    assert (tmp_path / ".config" / "clearance" / "signing-key").stat().st_mode & 0o777 == 0o600
