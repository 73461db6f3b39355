"""A zoo as ``clearance train`` writes it: ``manifest.json`` naming each frozen checkpoint with its
algorithm, training steps and run — read by the study and by ``select`` (a zoo is a set of
candidates)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from clearance.errors import InvalidInputError, expected


@dataclass
class ZooEntry:
    name: str
    path: Path
    algo: str
    timesteps: int
    #: The training run it comes from: ``ppo``/``sac`` (the reward zoo), ``safe-ppo`` …
    run: str = ""

    def __post_init__(self) -> None:
        self.run = self.run or self.algo

    @property
    def reward_zoo(self) -> bool:
        return self.run == self.algo and self.algo != "baseline"


def load_zoo(zoo: Path) -> list[ZooEntry]:
    manifest_path = zoo / "manifest.json"
    if not zoo.is_dir():
        raise InvalidInputError(expected("a zoo directory", str(zoo)))
    if not manifest_path.is_file():
        raise InvalidInputError(expected("a zoo with manifest.json (made by clearance train)", str(zoo)))
    try:
        manifest = json.loads(manifest_path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InvalidInputError(expected("a readable zoo manifest", f"{manifest_path} ({exc.__class__.__name__})")) from None
    entries = [ZooEntry(c["name"], zoo / c["dir"], c["algo"], int(c["timesteps"]), str(c.get("run", c["algo"])))
               for c in manifest.get("controllers", []) if isinstance(c, dict) and {"name", "dir", "algo", "timesteps"} <= set(c)]
    if not entries:
        raise InvalidInputError(expected("a zoo with at least one checkpoint", f"{zoo} (empty)"))
    # The reward zoo first (PPO, then SAC), then each safety-aware run.
    return sorted(entries, key=lambda e: (not e.reward_zoo, e.run, e.algo != "ppo", e.algo, e.timesteps))
