"""Run the command line as a user would: in this process (``main(argv)``, the default: a CLI
test pays no interpreter start-up), or as the real console script (``run_process``) where the
test is about the process itself — exit codes set by signals, a child's output on the gate's
file descriptors, a hang, a pipe."""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

CLEARANCE = str(Path(sys.executable).with_name("clearance"))
#: What every run sees, in process or not: no display, a fixed terminal width.
BASE_ENV = {"SDL_VIDEODRIVER": "dummy", "COLUMNS": "120"}


def run_process(*args: str, timeout: float = 300, cwd: str | None = None, env: dict | None = None
                ) -> subprocess.CompletedProcess:
    """The real console script in its own process."""
    full_env = {**os.environ, **BASE_ENV, **(env or {})}
    return subprocess.run([CLEARANCE, *args], capture_output=True, text=True, timeout=timeout, cwd=cwd, env=full_env)


def run_cli(*args: str, timeout: float = 300, cwd: str | None = None, env: dict | None = None,
            process: bool = False) -> subprocess.CompletedProcess:
    """``clearance ARGS`` through ``clearance.cli.main`` in this process (``process=True``: its own
    process), with what a user sees: the exit code, stdout and stderr."""
    if process or env:
        # An environment is read when a process starts (PYTHONPATH), and a user's module may read it
        # at import (an adapter naming its model file): in this process that module is already imported.
        return run_process(*args, timeout=timeout, cwd=cwd, env=env)
    from clearance.cli import main

    out, err = io.StringIO(), io.StringIO()
    handlers = {sig: signal.getsignal(sig) for sig in (signal.SIGTERM, signal.SIGHUP)}
    with _environment(BASE_ENV), _directory(cwd), contextlib.redirect_stdout(out), \
            contextlib.redirect_stderr(err):
        try:
            code = main(list(args))
        finally:
            for sig, handler in handlers.items():  # main() installs its own; the test process keeps pytest's
                signal.signal(sig, handler)
    return subprocess.CompletedProcess([CLEARANCE, *args], code, out.getvalue(), err.getvalue())


@contextlib.contextmanager
def _environment(values: dict):
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update({k: str(v) for k, v in values.items()})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextlib.contextmanager
def _directory(cwd):
    if cwd is None:
        yield
        return
    here = os.getcwd()
    os.chdir(cwd)
    try:
        yield
    finally:
        os.chdir(here)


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


def run_process_json(*args: str, **kw) -> tuple[int, dict]:
    """``run_json`` in the console script's own process."""
    return run_json(*args, process=True, **kw)


def assert_exit_says_decision(code: int, payload: dict) -> None:
    """The exit code is the decision the JSON reports (0 approve, 1 reject, 3 continue): what a
    pipeline acting on the exit code acts on."""
    from clearance.errors import EXIT_APPROVE, EXIT_CONTINUE, EXIT_REJECT

    assert code == {"approve": EXIT_APPROVE, "reject": EXIT_REJECT, "continue": EXIT_CONTINUE}[payload["decision"]], \
        (code, payload.get("decision"))


#: The first word of a verdict as ``validate`` prints it, and the decision it names.
_SHOWN = {"APPROVE": "approve", "REJECT": "reject", "CONTINUE": "continue", "INCONCLUSIVE": "continue"}


def decision_shown(proc: subprocess.CompletedProcess) -> str:
    """The decision a finished ``validate`` showed its user: its ``--json`` object's, else its verdict line's."""
    text = proc.stdout.strip()
    assert text, ("nothing on stdout", proc.returncode, proc.stderr)
    if text.startswith("{"):
        return json.loads(text)["decision"]
    first = text.split(maxsplit=1)[0]
    assert first in _SHOWN, ("no verdict line", text[:200], proc.stderr)
    return _SHOWN[first]


def assert_decided(proc: subprocess.CompletedProcess) -> str:
    """A campaign ran to its end and said a decision, the one its exit code says (no traceback,
    no runtime failure); the decision, for the caller's own checks."""
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.returncode in (0, 1, 3), (proc.returncode, proc.stderr)
    decision = decision_shown(proc)
    assert_exit_says_decision(proc.returncode, {"decision": decision})
    return decision
