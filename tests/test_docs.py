"""The documentation site builds with --strict (a broken link, a docstring that names a parameter the
signature lacks, a page missing from the nav all fail), and the README stays a guide."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_the_docs_build_strictly(tmp_path):
    mkdocs = shutil.which("mkdocs", path=str(Path(sys.executable).parent))
    if mkdocs is None:
        pytest.skip("mkdocs is not installed (the dev extra installs it)")
    proc = subprocess.run([mkdocs, "build", "--strict", "--site-dir", str(tmp_path / "site")], cwd=ROOT,
                          capture_output=True, text=True, timeout=300,
                          env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (tmp_path / "site" / "reference" / "api" / "index.html").is_file()


def test_the_readme_is_a_guide_that_a_newcomer_can_read():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 250
    order = [text.index(h) for h in ("## Install", "## A first validation", "## Your own agent", "## In CI",
                                     "## The Python API", "## Where to go next")]
    assert order == sorted(order)
    for link in ("docs/guides/validating.md", "docs/guides/gym.md", "ARCHITECTURE.md", "CONTRIBUTING.md"):
        assert link in text and (ROOT / link).is_file()
