"""One loader per controller format, in a registry keyed by what the source names
(``source.py``): each builds the controller with its identity (``load``) and says what action
space it declares without running its code where it can (``declared_space``). In-memory
objects handed to the Python API are ``runs/objects.py``'s."""

from __future__ import annotations

import inspect
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from clearance._imports import import_attribute
from clearance.errors import ControllerLoadError, expected
from clearance.policies import checkpoint
from clearance.policies.base import LoadedController, declared_space, sha256_file, sha256_files, sha256_text
from clearance.policies.builtin_identity import builtin_identity, recorded_as
from clearance.policies.mlp import exported_files, load_exported
from clearance.policies.sb3 import predict_rows
from clearance.policies.source import ControllerSource, SourceKind

if TYPE_CHECKING:
    from clearance.domains.base import Domain


class _FunctionController:
    def __init__(self, fn: Callable[[np.ndarray], Any]) -> None:
        self._fn = fn

    def act(self, observations: np.ndarray, generators: Sequence[np.random.Generator] | None = None
            ) -> np.ndarray:
        return self._fn(observations)


class PredictController:
    """Anything with SB3's ``predict(observation, deterministic=True) -> (actions, state)``:
    an SB3 model in memory, an imitation policy, an RL Zoo wrapper — called with one observation
    (a batch of one) at a time."""

    def __init__(self, model: Any) -> None:
        self.model = model
        space = getattr(model, "observation_space", None)
        shape = getattr(space, "shape", None)
        # The engine hands observations flattened (row-major); a matrix Box (highway-env's
        # kinematics) goes back to its shape, as SB3's predict checks it.
        self._shape = tuple(int(v) for v in shape) if shape else None
        self.observation_dim = int(np.prod(self._shape)) if self._shape else None
        aspace = getattr(model, "action_space", None)
        ashape = getattr(aspace, "shape", None)
        self.action_dim = int(ashape[0]) if ashape and len(ashape) == 1 else None

    def act(self, observations: np.ndarray, generators: Sequence[np.random.Generator] | None = None
            ) -> np.ndarray:
        return predict_rows(self.model, observations, self._shape)


def as_controller(obj: Any, *, functions: bool = False) -> Any | None:
    """``obj`` as a controller: itself with ``act``, a PredictController with ``predict``, a plain
    function ``f(observations) -> actions`` (with ``functions``), else None."""
    if callable(getattr(obj, "act", None)):
        return obj
    if callable(getattr(obj, "predict", None)):
        return PredictController(obj)
    if functions and callable(obj):
        return _FunctionController(obj)
    return None


def _zoo_name(directory: Path, fallback: str) -> str:
    try:
        meta = json.loads((directory / "policy.json").read_text())
        return str(meta.get("name") or fallback)
    except (OSError, ValueError):
        return fallback


@dataclass(frozen=True)
class Format:
    """How one kind of source is loaded (in this process) and what action space it declares
    (None: only a size, or not readable without running its code — the probe says)."""

    load: Callable[[ControllerSource, Domain, bool, str | None], LoadedController]
    declared_space: Callable[[ControllerSource, Domain], dict[str, Any] | None]


def _load_builtin(source: ControllerSource, domain: Domain, trust: bool, vecnormalize: str | None) -> LoadedController:
    factory = domain.builtin_controllers()[source.text]
    return LoadedController(factory(), source.text, builtin_identity(factory), source.text, "builtin",
                            recorded_as=recorded_as(factory))


def _load_sb3(source: ControllerSource, domain: Domain, trust: bool, vecnormalize: str | None) -> LoadedController:
    zip_path = source.path
    if zip_path is None or not zip_path.is_file():
        raise ControllerLoadError(expected("an existing SB3 model file", str(zip_path)))
    loaded = _load_checkpoint(source.text, checkpoint.from_zip(zip_path, Path(vecnormalize) if vecnormalize else None),
                              trust, domain, zip_path.stem)
    if vecnormalize:
        loaded.options["vecnormalize"] = vecnormalize
    return loaded


def _load_zoo_run(source: ControllerSource, domain: Domain, trust: bool, vecnormalize: str | None) -> LoadedController:
    path = Path(source.text)
    # Named as RL Zoo names the run: algo/Env_N (every run of every algorithm is Env_1 otherwise).
    name = f"{path.resolve().parent.name}/{path.name}"
    return _load_checkpoint(source.text, checkpoint.from_run_folder(path), trust, domain, name)


def _load_onnx(source: ControllerSource, domain: Domain, trust: bool, vecnormalize: str | None) -> LoadedController:
    from clearance.policies.onnx import OnnxController
    from clearance.policies.onnx_files import onnx_files

    onnx_path = source.path
    if onnx_path is None or not onnx_path.is_file():
        raise ControllerLoadError(expected("an existing ONNX model file", str(onnx_path)))
    files = onnx_files(onnx_path)  # the model and its external-data files: all of it is the controller
    digest = sha256_file(onnx_path) if len(files) == 1 else sha256_files(files)
    loaded = LoadedController(OnnxController(onnx_path, domain), onnx_path.stem, digest, source.text, "onnx")
    if len(files) > 1:
        loaded.options["external_data"] = ",".join(f.name for f in files[1:])
    return loaded


def _load_exported(source: ControllerSource, domain: Domain, trust: bool, vecnormalize: str | None) -> LoadedController:
    path = Path(source.text)
    files = exported_files(path)
    missing = [f.name for f in files if not f.is_file()]
    if missing:
        raise ControllerLoadError(expected("an exported policy directory (policy.json and policy.npz) or an RL Zoo "
                                           "run folder (<Env>.zip and <Env>/config.yml)", f"{path} without {missing[0]}"))
    return LoadedController(load_exported(path), _zoo_name(path, path.name), sha256_files(files), source.text, "exported")


def _module(source: ControllerSource, domain: Domain, trust: bool, vecnormalize: str | None) -> LoadedController:
    return _load_module(source.text)


def _zip_space(zip_path: Path) -> dict[str, Any] | None:
    from clearance.policies.sb3 import discrete_n, open_sb3_zip

    kind, _, fields = open_sb3_zip(zip_path).space("action_space")
    return {"kind": "discrete", "n": discrete_n(fields) or 0, "dim": 0} if kind == "Discrete" else None


def _no_space(source: ControllerSource, domain: Domain) -> dict[str, Any] | None:
    return None


#: Every kind of source, its loader and its declared space (a module's is its probe's: ``loader.controller_space``).
FORMATS: dict[SourceKind, Format] = {
    "builtin": Format(_load_builtin, lambda s, d: declared_space(d.builtin_controllers()[s.text])),
    "sb3": Format(_load_sb3, lambda s, d: _zip_space(s.path) if s.path is not None else None),
    "zoo_run": Format(_load_zoo_run, lambda s, d: _zip_space(checkpoint.from_run_folder(Path(s.text)).zip)),
    "onnx": Format(_load_onnx, _no_space),
    "exported": Format(_load_exported, lambda s, d: declared_space(load_exported(Path(s.text)))),
    "module": Format(_module, _no_space),
}


def _load_checkpoint(source: str, ck: checkpoint.Checkpoint, trust: bool, domain: Any, name: str) -> LoadedController:
    controller = checkpoint.build_controller(ck, trust_model_code=trust, domain=domain)
    loaded = LoadedController(controller, name, sha256_files(ck.files), source, "sb3")
    if ck.statistics is not None:
        loaded.options["statistics"] = ck.statistics.name
    if ck.frame_stack:
        loaded.options["frame_stack"] = str(ck.frame_stack)
    if ck.env_id:
        loaded.options["env_id"] = ck.env_id
    return loaded


def _load_module(source: str) -> LoadedController:
    module, obj = import_attribute(source, "controller", ControllerLoadError)
    attr = source.partition(":")[2]
    built: Any = obj  # what the user's code hands over: the object, an instance, a factory's result
    if inspect.isclass(obj):
        built = obj() if hasattr(obj, "act") or hasattr(obj, "predict") else None
        controller = as_controller(built) if built is not None else None
    else:
        controller = as_controller(obj)
    if controller is None and callable(obj):
        params: Mapping[str, Any]
        try:
            params = inspect.signature(obj).parameters
        except (TypeError, ValueError):
            params = {}
        made = obj() if len(params) == 0 else None
        controller = as_controller(made) if made is not None else None
        built = made if controller is not None else obj
        controller = controller or as_controller(obj, functions=True)
    if controller is None:
        raise ControllerLoadError(expected(f"a controller or callable at {source}", type(obj).__name__))
    file = getattr(module, "__file__", None)
    # The module's source and *which* callable of it: two factories in one file are two controllers.
    digest = sha256_text((sha256_file(file) if file else sha256_text(source)) + ":" + attr)
    declared = next((d for d in (getattr(built, "clearance_identity", None), getattr(controller, "clearance_identity", None),
                                 getattr(module, "CLEARANCE_IDENTITY", None)) if d is not None), None)
    options: dict[str, str] = {}
    if declared is not None:
        digest = _declared_identity(digest, declared, Path(file).parent if file else Path.cwd(), source)
        options["identity"] = "declared"
    return LoadedController(controller, attr, digest, source, "module", options)


def _declared_identity(source_digest: str, declared: Any, base: Path, source: str) -> str:
    """The adapter's source digest combined with the files (or the digest) it declares."""
    if callable(declared):
        declared = declared()
    if isinstance(declared, str) and declared:
        return sha256_text(source_digest + ":" + declared)
    if isinstance(declared, (list, tuple)) and declared and all(isinstance(p, (str, Path)) for p in declared):
        paths = [p if Path(p).is_absolute() else base / p for p in map(Path, declared)]
        missing = [str(p) for p in paths if not p.is_file()]
        if missing:
            raise ControllerLoadError(expected(f"the files {source} declares in its identity", f"{missing[0]} missing"))
        return sha256_text(source_digest + ":" + sha256_files(paths))
    raise ControllerLoadError(expected("CLEARANCE_IDENTITY / clearance_identity: a list of file paths or a digest "
                                       "string", repr(declared)[:80]))


