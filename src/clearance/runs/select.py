"""A selection's inputs, resolved as a campaign's are (``runs/inputs.py``): the domain, conditions
and spec from plain values, and the candidates — controller sources, a zoo (its manifest or
folder), a folder of checkpoints, a glob — each loaded (and probed, if it runs user code) once.
``clearance select`` and ``clearance.select`` both build their settings here."""

from __future__ import annotations

import glob
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from clearance.conditions import ConditionDistribution
from clearance.domains import Domain
from clearance.errors import ControllerLoadError, InvalidInputError, expected
from clearance.policies.base import LoadedController
from clearance.policies.loader import load_controller
from clearance.runs.inputs import resolve_conditions, resolve_domain, resolve_spec
from clearance.runs.selection import SelectSettings
from clearance.runs.zoo import load_zoo
from clearance.safety import SafetySpec

#: What a folder of checkpoints holds: each of these is one candidate.
CHECKPOINT_SUFFIXES = (".zip", ".onnx")


def expand_candidates(specs: Sequence[str], domain: Domain, trust_model_code: bool = False) -> list[LoadedController]:
    """Controller specs, zoo manifests (or their folders), folders of checkpoints and globs, in order."""
    loaded: list[LoadedController] = []
    for spec in specs:
        path = Path(spec)
        if path.name == "manifest.json" or (path.is_dir() and (path / "manifest.json").is_file()):
            for entry in load_zoo(path.parent if path.name == "manifest.json" else path):
                loaded.append(replace(load_controller(str(entry.path), domain), name=entry.name))
        elif any(ch in spec for ch in "*?["):
            matches = sorted(glob.glob(spec))
            if not matches:
                raise InvalidInputError(expected("a glob that matches checkpoints", spec))
            loaded += [load_controller(m, domain, trust_model_code=trust_model_code) for m in matches]
        elif path.is_dir():
            loaded += _folder(path, domain, trust_model_code)
        else:
            loaded.append(load_controller(spec, domain, trust_model_code=trust_model_code))
    return loaded


def _folder(path: Path, domain: Domain, trust_model_code: bool) -> list[LoadedController]:
    """A folder that is one controller (an export, an RL Zoo run), else each checkpoint in it."""
    try:
        return [load_controller(str(path), domain, trust_model_code=trust_model_code)]
    except ControllerLoadError:
        pass
    children = sorted(p for p in path.iterdir()
                      if p.suffix in CHECKPOINT_SUFFIXES or (p.is_dir() and not p.name.startswith(".")))
    if not children:
        raise InvalidInputError(expected("a folder of checkpoints (.zip, .onnx or policy folders)", str(path)))
    return [load_controller(str(c), domain, trust_model_code=trust_model_code) for c in children]


def selection_settings(candidates: Sequence[str | LoadedController], *, domain: str | Domain | None = None,
                       conditions: str | Path | ConditionDistribution | None = None,
                       spec: str | Path | SafetySpec | None = None, trust_model_code: bool = False,
                       **options: Any) -> SelectSettings:
    """The settings of a selection among ``candidates`` (sources as ``expand_candidates`` reads them,
    or loaded controllers); ``options``: the rest of :class:`SelectSettings`."""
    chosen, name = resolve_domain(domain)
    loaded = [c for c in candidates if isinstance(c, LoadedController)]
    named = expand_candidates([str(c) for c in candidates if not isinstance(c, LoadedController)], chosen,
                              trust_model_code)
    return SelectSettings(candidates=loaded + named, domain=chosen, conditions=resolve_conditions(chosen, conditions),
                          spec=resolve_spec(chosen, spec), domain_ref=name if domain is not None else None, **options)
