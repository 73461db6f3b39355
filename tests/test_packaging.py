"""The package as others install it: ranges not pins, Python 3.12/3.13, a complete sdist."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tarfile
import tomllib
from pathlib import Path

import pytest

from tests.cli.helpers import assert_decided, assert_exit_says_decision

ROOT = Path(__file__).resolve().parents[1]
INTERPRETERS = ("python3.12", "python3.13")


#: What the installed commands run under: no display, bytecode cached as a user's Python caches it
#: (an environment that forbids it would recompile scipy for every command), and no PYTHONPATH (one
#: naming a checkout's src/ would run the checkout, not the installed package).
RUN_ENV = {**{k: v for k, v in os.environ.items() if k not in ("PYTHONDONTWRITEBYTECODE", "PYTHONPATH")},
           "SDL_VIDEODRIVER": "dummy"}


def _find(name: str) -> str | None:
    """An interpreter that runs (a pyenv shim without a selected version does not)."""
    pyenv = Path(os.environ.get("PYENV_ROOT", Path.home() / ".pyenv")) / "versions"
    candidates = [str(v / "bin" / name) for v in sorted(pyenv.glob(name.removeprefix("python") + ".*"), reverse=True)]
    candidates += [c for c in (shutil.which(name),) if c]
    for candidate in candidates:
        try:
            if subprocess.run([candidate, "--version"], capture_output=True, timeout=30).returncode == 0:
                return candidate
        except (OSError, subprocess.TimeoutExpired):
            continue
    return None


def test_dependencies_are_ranges_and_the_exact_versions_live_in_constraints():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = project["dependencies"] + [d for ds in project["optional-dependencies"].values() for d in ds]
    assert not [d for d in declared if "==" in d], declared
    assert project["requires-python"] == ">=3.11"
    pinned = [line for line in (ROOT / "constraints.txt").read_text().splitlines() if line and not line.startswith("#")]
    assert all("==" in line for line in pinned) and any(line.startswith("torch==2.13.0") for line in pinned)


def _pins(name: str) -> dict[str, str]:
    lines = (ROOT / name).read_text().splitlines()
    pairs = (line.split("==") for line in lines if line and not line.startswith("#"))
    return {re.sub(r"[-_.]+", "-", k).lower(): v for k, v in pairs}


def test_the_lowest_lock_pins_every_declared_lower_bound():
    """`make test-lowest` runs the suite on constraints-lowest.txt; it must pin each runtime and
    feature dependency at exactly the lower bound pyproject declares (a bound nobody tested is
    a guess), and differ from constraints.txt only there."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = project["optional-dependencies"]
    declared = project["dependencies"] + [d for extra in ("train", "ray", "onnx", "parquet") for d in extras[extra]]
    lowest, lock = _pins("constraints-lowest.txt"), _pins("constraints.txt")
    bounds = {}
    for requirement in declared:
        name, low = re.fullmatch(r"([A-Za-z0-9_.-]+)>=([0-9.]+),<[0-9.]+", requirement).groups()
        bounds[re.sub(r"[-_.]+", "-", name).lower()] = low
    assert {k: lowest.get(k) for k in bounds} == bounds
    assert {k: v for k, v in lowest.items() if k not in bounds} == {k: v for k, v in lock.items() if k not in bounds}


def test_the_sdist_carries_tests_examples_and_the_license(tmp_path):
    from setuptools import build_meta

    os.chdir(ROOT)
    name = build_meta.build_sdist(str(tmp_path))
    with tarfile.open(tmp_path / name) as tar:
        members = {m.split("/", 1)[1] for m in tar.getnames() if "/" in m}
    for wanted in ("LICENSE", "src/clearance/py.typed", "tests/test_api.py", "examples/pid_integrator.py",
                   "tests/fixtures/checkpoints/ppo-tanh.zip", "constraints.txt", "conftest.py"):
        assert wanted in members, wanted


@pytest.mark.parametrize("interpreter", INTERPRETERS)
def test_pip_install_without_extras_works_on(interpreter, tmp_path):
    python = _find(interpreter)
    if python is None:
        pytest.skip(f"{interpreter} not on this machine")
    venv = tmp_path / "venv"
    # The suite's own pip installs into the new environment (``--python``: pip runs there, under
    # its interpreter, and resolves and builds for it), which spares installing pip into it first
    # (ensurepip: ~4.5 s a run). --no-compile: what is imported compiles on first use and is cached
    # then (byte-compiling all of scipy and matplotlib up front took half of the install).
    subprocess.run([python, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    pip = subprocess.run([sys.executable, "-m", "pip", "--python", str(venv / "bin" / "python"), "install", "--quiet",
                          "--no-compile", "--disable-pip-version-check", str(ROOT)],
                         capture_output=True, text=True, timeout=900)
    assert pip.returncode == 0, pip.stderr[-2000:]
    run = subprocess.run([str(venv / "bin" / "clearance"), "validate", "--controller", "tuned-heuristic",
                          "--max-rollouts", "30", "--allow-no-approval", "--json"], capture_output=True, text=True, timeout=300,
                         env=RUN_ENV, cwd=tmp_path)
    assert_decided(run)
    assert '"decision"' in run.stdout
    if interpreter == INTERPRETERS[-1] or _find(INTERPRETERS[-1]) is None:
        # What the wheel carries does not depend on the interpreter: checked once, on the newest.
        _the_demo_runs_without_a_checkout(venv / "bin" / "clearance", tmp_path)
        _the_readme_commands_run_without_a_checkout(venv / "bin" / "clearance", tmp_path)


def _the_demo_runs_without_a_checkout(clearance, cwd):
    """Without a checkout, the demo is the same as in one: both shipped checkpoints (issue 22)."""
    demo = subprocess.run([str(clearance), "demo", "--json"], capture_output=True, text=True, timeout=600,
                          env=RUN_ENV, cwd=cwd)
    verdicts = json.loads(demo.stdout)["demo"]
    assert [v["controller"]["name"] for v in verdicts] == ["PPO-4M", "BC-EXPERT2-PPO-250k"]
    assert_exit_says_decision(demo.returncode, verdicts[-1])  # the demo exits with its last verdict's code


def _the_readme_commands_run_without_a_checkout(clearance, cwd):
    """What the README names ships in the wheel: the example specs and conditions by name
    (``example:cartpole``), the demo policies (``demo:NAME``), each giving its verdict."""
    def run(*args):
        return subprocess.run([str(clearance), *args], capture_output=True, text=True, timeout=600, cwd=cwd,
                              env=RUN_ENV)

    listed = run("examples", "--json")
    assert listed.returncode == 0, listed.stderr
    names = {e["name"]: e["path"] for e in json.loads(listed.stdout)["examples"]}
    assert {"example:cartpole", "example:hopper_randomized", "demo:ppo-4M"} <= set(names)
    assert "site-packages" in names["example:cartpole"]
    assert run("spec", "check", "example:cartpole", "--domain", "gym:CartPole-v1").returncode == 0
    readme = run("validate", "--controller", "tuned-heuristic", "--conditions", "nominal", "--json")
    assert readme.returncode == 0, readme.stderr  # the tuned heuristic lands under nominal
    judged = run("validate", "--domain", "gym:CartPole-v1", "--controller", "random", "--spec", "example:cartpole",
                 "--json")
    assert judged.returncode == 1 and json.loads(judged.stdout)["spec"] == "upright", judged.stderr
    approved = run("validate", "--controller", "demo:bc-expert2-ppo-250k", "--json")
    assert approved.returncode == 0, approved.stderr


def test_the_shipped_demo_checkpoints_are_the_studys_strongest():
    """The package's demo/ copies are byte for byte the zoo's exported policies that the study
    ranks strongest in the reward zoo and the safe zoo (so a new study cannot leave them stale)."""
    from clearance.cli.zoo import DEMO, demo_checkpoint, strongest_zoo_checkpoint

    os.chdir(ROOT)
    picks = {"reward zoo": strongest_zoo_checkpoint(safe=False), "safe zoo": strongest_zoo_checkpoint(safe=True)}
    for label, name in DEMO:
        assert picks[label] is not None and picks[label].name == name
        for f in ("policy.json", "policy.npz"):
            assert (demo_checkpoint(name) / f).read_bytes() == (picks[label] / f).read_bytes()
