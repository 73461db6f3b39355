"""Run the real console script, as a user would."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

CLEARANCE = str(Path(sys.executable).with_name("clearance"))


def run_cli(*args: str, timeout: float = 300, cwd: str | None = None, env: dict | None = None) -> subprocess.CompletedProcess:
    full_env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "COLUMNS": "120", **(env or {})}
    return subprocess.run([CLEARANCE, *args], capture_output=True, text=True, timeout=timeout, cwd=cwd, env=full_env)


def run_json(*args: str, **kw) -> tuple[int, dict]:
    proc = run_cli(*args, "--json", **kw)
    assert proc.stdout, proc.stderr
    return proc.returncode, json.loads(proc.stdout)


def assert_one_line_error(proc: subprocess.CompletedProcess, code: int, *fragments: str) -> None:
    assert proc.returncode == code, (proc.returncode, proc.stdout, proc.stderr)
    err = proc.stderr.strip()
    assert "Traceback" not in proc.stderr
    assert len(err.splitlines()) == 1, err
    assert "expected" in err, err
    for fragment in fragments:
        assert fragment in err, (fragment, err)


def assert_matches_output_schema(payload: dict) -> None:
    """``payload`` (a --json object) validates against the schema the package ships."""
    from importlib import resources

    import jsonschema

    schema = json.loads(resources.files("clearance").joinpath("schemas/output-v1.json").read_text())
    errors = [e.message for e in jsonschema.Draft202012Validator(schema).iter_errors(payload)]
    assert not errors, (payload.get("command"), errors[:3])
