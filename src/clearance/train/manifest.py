"""The zoo's manifest (``manifest.json``): every run's settings, notes and checkpoints.

Several runs may train into one zoo at once; each merges only its own run into the file
under a lock (``write_manifest``), and every write is atomic.
"""

from __future__ import annotations

import json
import platform
from pathlib import Path
from typing import Any

from clearance._files import write_text_atomically
from clearance.errors import InvalidInputError, expected
from clearance.train.steps import format_steps

MANIFEST = "manifest.json"


def checkpoint_name(run: str, steps: int) -> str:
    """``PPO-1M`` for the reward zoo, ``SAFE-PPO-1M`` for the safe zoo."""
    return f"{run.upper()}-{format_steps(steps)}"


def checkpoint_dir(run: str, steps: int) -> str:
    return f"{run}-{format_steps(steps)}"


def run_of(controller: dict[str, Any]) -> str:
    return controller.get("run", controller["algo"])


def read_manifest(out: Path) -> dict[str, Any]:
    path = out / MANIFEST
    if not path.exists():
        return {"format": "clearance-zoo", "version": 1, "runs": {}, "controllers": []}
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InvalidInputError(expected("a readable zoo manifest", f"{path} ({exc.__class__.__name__})")) from None
    if not isinstance(data, dict) or data.get("format") != "clearance-zoo":
        raise InvalidInputError(expected("a clearance zoo manifest", str(path)))
    return data


def write_manifest(out: Path, manifest: dict[str, Any], algo: str | None = None) -> None:
    """Write the manifest atomically; with ``algo``, merge only that run into what is on disk.

    Several runs (PPO and SAC) may train into one zoo at once: each holds an exclusive lock
    while it re-reads the file and replaces its own run and controllers, so no run's
    entries are lost to another's write.
    """
    import fcntl

    with open(out / ".manifest.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if algo is not None:
            on_disk = read_manifest(out)
            on_disk["runs"][algo] = manifest["runs"][algo]
            mine = [c for c in manifest.get("controllers", []) if run_of(c) == algo]
            others = [c for c in on_disk.get("controllers", []) if run_of(c) != algo]
            on_disk["controllers"] = sorted(others + mine, key=lambda c: (run_of(c), c["timesteps"]))
            manifest = on_disk
        # Atomic: a kill never leaves half a manifest.
        write_text_atomically(out / MANIFEST, json.dumps(manifest, indent=2, sort_keys=False) + "\n")


def library_versions() -> dict[str, str]:
    import gymnasium
    import numpy
    import stable_baselines3
    import torch

    from clearance import __version__

    return {"clearance": __version__, "python": platform.python_version(), "torch": torch.__version__,
            "stable_baselines3": stable_baselines3.__version__, "gymnasium": gymnasium.__version__,
            "numpy": numpy.__version__}


def note(manifest: dict[str, Any], algo: str, text: str) -> None:
    """Append a note to a run (what happened that its checkpoints do not say)."""
    manifest["runs"].setdefault(algo, {"notes": []}).setdefault("notes", []).append(text)
