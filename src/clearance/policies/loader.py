"""Resolve a controller specification to a loaded controller with its identity.

Specifications: a built-in name of the domain (``tuned-heuristic``); a directory in the
exported format (``models/ppo-7M``); ``sb3:PATH.zip`` (or a path ending in .zip);
``module:callable`` (a Controller, a class or factory returning one, or a plain function
``f(observations) -> actions``).
"""

from __future__ import annotations

import inspect
import json
from pathlib import Path
from typing import Any

import numpy as np

from clearance.errors import ControllerLoadError, expected
from clearance._imports import import_attribute
from clearance.policies.base import LoadedController, sha256_file, sha256_files, sha256_text
from clearance.policies.mlp import exported_files, load_exported


class _FunctionController:
    def __init__(self, fn) -> None:
        self._fn = fn

    def act(self, observations: np.ndarray, generators=None) -> np.ndarray:
        return self._fn(observations)


def _zoo_name(directory: Path, fallback: str) -> str:
    try:
        meta = json.loads((directory / "policy.json").read_text())
        return str(meta.get("name") or fallback)
    except (OSError, ValueError):
        return fallback


def runs_user_code(spec: str, trust_model_code: bool) -> bool:
    """Whether loading ``spec`` executes code the gate did not write: a ``module:callable``
    import, or an SB3 zip unpickled by SB3 itself (``--trust-model-code``)."""
    path = Path(spec[4:] if spec.startswith("sb3:") else spec)
    if spec.startswith("sb3:") or path.suffix == ".zip":
        return trust_model_code
    return ":" in spec and not path.exists()


def load_controller(spec: str, domain: Any, *, trust_model_code: bool = False) -> LoadedController:
    """The controller ``spec`` with its identity, for the deciding process.

    Built-in, exported and plain SB3 controllers are our own code and load here. A
    controller that runs user code is probed in a child process and comes back as a
    :class:`ControllerRef` that each worker loads itself (``policies/isolated.py``).
    """
    if not isinstance(spec, str) or not spec:
        raise ControllerLoadError(expected("a controller specification", spec))
    if spec in domain.builtin_controllers() or not runs_user_code(spec, trust_model_code):
        return load_controller_here(spec, domain, trust_model_code=trust_model_code)
    from clearance.policies.isolated import ControllerRef, probe

    name, sha, kind, obs_dim, act_dim = probe(spec, domain, trust_model_code)
    loaded = LoadedController(ControllerRef(spec, trust_model_code), name, sha, spec, kind)
    check_dims(name, obs_dim, act_dim, domain)
    return loaded


def load_controller_here(spec: str, domain: Any, *, trust_model_code: bool = False) -> LoadedController:
    """Load ``spec`` in this process (workers, probes, and our own controllers)."""
    if not isinstance(spec, str) or not spec:
        raise ControllerLoadError(expected("a controller specification", spec))
    builtins = domain.builtin_controllers()
    if spec in builtins:
        factory = builtins[spec]
        source = inspect.getsource(factory) if inspect.isclass(factory) else repr(factory)
        # The identity of a built-in is its code: a changed heuristic is another controller.
        return LoadedController(factory(), spec, sha256_text(source), spec, "builtin")
    path_text = spec[4:] if spec.startswith("sb3:") else spec
    path = Path(path_text)
    if spec.startswith("sb3:") or path.suffix == ".zip":
        if not path.is_file():
            raise ControllerLoadError(expected("an existing SB3 model file", str(path)))
        if trust_model_code:
            from clearance.policies.sb3 import TrustedSB3Controller

            controller: Any = TrustedSB3Controller(path)
        else:
            from clearance.policies.sb3 import read_sb3_zip

            controller = read_sb3_zip(path)
        loaded = LoadedController(controller, path.stem, sha256_file(path), spec, "sb3")
    elif path.is_dir():
        files = exported_files(path)
        missing = [f.name for f in files if not f.is_file()]
        if missing:
            raise ControllerLoadError(expected("an exported policy directory with policy.json and policy.npz",
                                               f"{path} without {missing[0]}"))
        controller = load_exported(path)
        loaded = LoadedController(controller, _zoo_name(path, path.name), sha256_files(files), spec, "exported")
    elif ":" in spec and not path.exists():
        module, obj = import_attribute(spec, "controller", ControllerLoadError)
        attr = spec.partition(":")[2]
        if hasattr(obj, "act"):
            controller = obj() if inspect.isclass(obj) else obj
        elif callable(obj):
            try:
                params = inspect.signature(obj).parameters
            except (TypeError, ValueError):
                params = {}
            made = obj() if len(params) == 0 else None
            controller = made if made is not None and hasattr(made, "act") else _FunctionController(obj)
        else:
            raise ControllerLoadError(expected(f"a controller or callable at {spec}", type(obj).__name__))
        file = getattr(module, "__file__", None)
        digest = sha256_file(file) if file else sha256_text(spec)
        loaded = LoadedController(controller, attr, digest, spec, "module")
    else:
        raise ControllerLoadError(expected(
            f"a built-in controller among {sorted(builtins)}, an exported policy directory, sb3:PATH.zip or module:callable",
            spec))
    check_fits(loaded, domain)
    return loaded


def check_fits(loaded: LoadedController, domain: Any) -> None:
    """Refuse a controller whose observation or action size does not fit the domain."""
    c = loaded.controller
    check_dims(loaded.name, getattr(c, "observation_dim", None), getattr(c, "action_dim", None), domain)


def check_dims(name: str, obs_dim: Any, act_dim: Any, domain: Any) -> None:
    if obs_dim is not None and obs_dim != domain.observation_dim:
        raise ControllerLoadError(expected(f"a controller for {domain.observation_dim}-dimensional observations",
                                           f"{name} taking {obs_dim}"))
    if act_dim is not None and act_dim != domain.action_dim:
        raise ControllerLoadError(expected(f"a controller with {domain.action_dim}-dimensional actions",
                                           f"{name} giving {act_dim}"))
