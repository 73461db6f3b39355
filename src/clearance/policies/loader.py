"""Resolve a controller source (what ``--controller`` names) to a loaded controller with its identity.

Specifications: a built-in name of the domain (``tuned-heuristic``); a directory in the
exported format (``models/ppo-7M``); an RL Zoo run folder (``logs/ppo/<Env>_1``);
``sb3:PATH.zip`` (or a path ending in .zip; its ``vecnormalize.pkl`` and config.yml are
found where RL Zoo puts them); ``onnx:FILE`` (or a path ending in .onnx);
``module:callable`` (a Controller, a class or factory returning one, an object with
SB3's ``predict(obs, deterministic=True)``, or a plain function ``f(observations) -> actions``).

The identity (SHA-256) covers every file the controller is built from. A
``module:callable`` adapter that reads files of its own declares them (module attribute
``CLEARANCE_IDENTITY`` or controller attribute ``clearance_identity``: a list of paths, or
a digest string); otherwise its identity is its source file only, and ``--resume``
refuses it.
"""

from __future__ import annotations

import inspect
import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from clearance._files import expand_source
from clearance._imports import import_attribute
from clearance.errors import ControllerLoadError, expected
from clearance.policies import checkpoint
from clearance.policies.base import LoadedController, declared_space, sha256_file, sha256_files, sha256_text
from clearance.policies.builtin_identity import builtin_identity, recorded_as
from clearance.policies.mlp import exported_files, load_exported
from clearance.policies.sb3 import predict_rows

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


def prefixed_path(source: str, prefix: str, suffix: str) -> Path | None:
    """The path of ``prefix:PATH`` or of a bare path ending in ``suffix``; else None."""
    if source.startswith(prefix + ":"):
        return Path(source[len(prefix) + 1:])
    return Path(source) if source.endswith(suffix) else None


def runs_user_code(source: str, trust_model_code: bool) -> bool:
    """Whether loading ``source`` executes code the gate did not write: a ``module:callable``
    import, an SB3 checkpoint unpickled by SB3 itself (``--trust-model-code``), or an ONNX
    model (onnxruntime parses and runs the graph: a native library on an untrusted file)."""
    if prefixed_path(source, "onnx", ".onnx") is not None:
        return True
    path = prefixed_path(source, "sb3", ".zip") or Path(source)
    if prefixed_path(source, "sb3", ".zip") is not None or (path.is_dir() and not (path / "policy.json").exists()):
        return trust_model_code
    return ":" in source and not path.exists()


def load_controller(source: str, domain: Domain, *, trust_model_code: bool = False,
                    vecnormalize: str | None = None, call_timeout: float | None = None,
                    memory_limit: int | None = None, check: bool = True) -> LoadedController:
    """The controller ``source`` with its identity, for the deciding process.

    Built-in, exported and plain SB3 controllers are our own code and load here. A
    controller that runs user code is probed in a child process and comes back as a
    :class:`ControllerRef` that each worker loads itself (``policies/isolated.py``).
    ``vecnormalize`` names a statistics file for an SB3 zip (else it is found where RL Zoo
    puts it). ``check=False`` leaves checking that it fits the domain to the caller
    (``check_fits``), who may choose another domain from what it declares. ``demo:NAME`` is
    a policy shipped in the package.
    """
    source = expand_source(source)  # type: ignore[assignment]  # a str stays a str
    if not isinstance(source, str) or not source:
        raise ControllerLoadError(expected("a controller specification", source))
    from clearance.domains.probed import is_probed

    # A plug-in domain's built-in controller is its code too: probed and run like user code.
    builtin = source in domain.builtin_controllers()
    if (builtin and not is_probed(domain)) or (not builtin and not runs_user_code(source, trust_model_code)):
        return load_controller_here(source, domain, trust_model_code=trust_model_code, vecnormalize=vecnormalize,
                                    check=check)
    from clearance.policies.isolated import CALL_TIMEOUT, MEMORY_LIMIT, ControllerRef, probe

    answer = probe(load_controller_here, source, domain, trust_model_code, vecnormalize)
    ref = ControllerRef(source, trust_model_code, vecnormalize, call_timeout or CALL_TIMEOUT, memory_limit or MEMORY_LIMIT)
    loaded = LoadedController(ref, answer.name, answer.sha256, source, answer.kind, answer.options,
                              declared=(answer.observation_dim, answer.action_dim, answer.space),
                              recorded_as=answer.recorded_as)
    if check:
        check_fits(loaded, domain)
    return loaded


def load_controller_here(source: str, domain: Domain, *, trust_model_code: bool = False,
                         vecnormalize: str | None = None, check: bool = True) -> LoadedController:
    """Load ``source`` in this process (workers, probes, and our own controllers)."""
    if not isinstance(source, str) or not source:
        raise ControllerLoadError(expected("a controller specification", source))
    builtins = domain.builtin_controllers()
    if source in builtins:
        factory = builtins[source]
        return LoadedController(factory(), source, builtin_identity(factory), source, "builtin",
                                recorded_as=recorded_as(factory))
    zip_path, onnx_path, path = prefixed_path(source, "sb3", ".zip"), prefixed_path(source, "onnx", ".onnx"), Path(source)
    if vecnormalize is not None and zip_path is None:
        raise ControllerLoadError(expected("--vecnormalize with an SB3 zip (sb3:PATH.zip)", source))
    if zip_path is not None:
        if not zip_path.is_file():
            raise ControllerLoadError(expected("an existing SB3 model file", str(zip_path)))
        loaded = _load_checkpoint(source, checkpoint.from_zip(zip_path, Path(vecnormalize) if vecnormalize else None),
                                  trust_model_code, domain, zip_path.stem)
        if vecnormalize:
            loaded.options["vecnormalize"] = vecnormalize
    elif onnx_path is not None:
        from clearance.policies.onnx import OnnxController

        if not onnx_path.is_file():
            raise ControllerLoadError(expected("an existing ONNX model file", str(onnx_path)))
        from clearance.policies.onnx_files import onnx_files

        files = onnx_files(onnx_path)  # the model and its external-data files: all of it is the controller
        digest = sha256_file(onnx_path) if len(files) == 1 else sha256_files(files)
        loaded = LoadedController(OnnxController(onnx_path, domain), onnx_path.stem, digest, source, "onnx")
        if len(files) > 1:
            loaded.options["external_data"] = ",".join(f.name for f in files[1:])
    elif path.is_dir() and not (path / "policy.json").exists() and checkpoint.is_zoo_run(path):
        # Named as RL Zoo names the run: algo/Env_N (every run of every algorithm is Env_1 otherwise).
        name = f"{path.resolve().parent.name}/{path.name}"
        loaded = _load_checkpoint(source, checkpoint.from_run_folder(path), trust_model_code, domain, name)
    elif path.is_dir():
        files = exported_files(path)
        missing = [f.name for f in files if not f.is_file()]
        if missing:
            raise ControllerLoadError(expected("an exported policy directory (policy.json and policy.npz) or an RL Zoo "
                                               "run folder (<Env>.zip and <Env>/config.yml)", f"{path} without {missing[0]}"))
        controller = load_exported(path)
        loaded = LoadedController(controller, _zoo_name(path, path.name), sha256_files(files), source, "exported")
    elif ":" in source and not path.exists():
        loaded = _load_module(source)
    else:
        raise ControllerLoadError(expected(
            f"a built-in controller among {sorted(builtins)}, an exported policy directory, an RL Zoo run folder, "
            "sb3:PATH.zip, onnx:PATH.onnx or module:callable", source))
    if check:
        check_fits(loaded, domain)
    network = numpy_forward(loaded.controller)
    if network is not None:
        loaded.options["forward"] = network.forward
    return loaded


def numpy_forward(controller: Any) -> Any:
    """The numpy network inside ``controller`` (through normalization and frame-stack wrappers),
    whose arithmetic a campaign records; None for other controllers."""
    seen = 0
    while controller is not None and seen < 8:
        if callable(getattr(controller, "set_forward", None)) and isinstance(getattr(controller, "forward", None), str):
            return controller
        controller, seen = getattr(controller, "inner", None), seen + 1
    return None


def match_forward(loaded: LoadedController, recorded: dict[str, Any]) -> None:
    """Compute ``loaded`` in the arithmetic ``recorded`` (a campaign's controller record) was
    computed in: a campaign recorded before the portable forward pass holds no ``forward``
    and was computed with ``einsum-1`` — its audit, replay and resume use that, so evidence
    of one campaign never mixes two arithmetics."""
    from clearance.errors import LedgerError
    from clearance.policies.arithmetic import FORWARDS, LEGACY

    target = numpy_forward(loaded.controller)
    if target is None:
        return
    want = recorded.get("forward", LEGACY)
    if want not in FORWARDS:
        raise LedgerError(expected(f"a forward pass this clearance computes ({', '.join(FORWARDS)})",
                                   f"a campaign computed with {want!r}"))
    target.set_forward(want)
    loaded.options["forward"] = want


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


def check_recorded_code(domain_ref: str, recorded: dict[str, Any], named: Sequence[str] = (),
                        trust_ledger_code: bool = False, trust_model_code: bool = False) -> None:
    """Refuse to import what a ledger names — a ``module:factory`` domain, a ``module:callable``
    (or unpickled, or ONNX) controller — unless the user named the same thing on the command line
    (``named``) or passed ``--trust-ledger-code``: a ledger is data, and a re-chained ledger can
    name any module (audit, replay)."""
    from clearance.errors import LedgerError

    spec = recorded.get("spec", "")
    # gym:ENV_ID names a registered environment, not a module (gym:pkg:ID would import pkg).
    names_module = ":" in (domain_ref[4:] if domain_ref.startswith("gym:") else domain_ref)
    code = [("domain", domain_ref)] if names_module else []
    if isinstance(spec, str) and (recorded.get("kind") in ("module", "onnx") or runs_user_code(spec, trust_model_code)):
        code.append(("controller", spec))
    for what, name in code:
        if not trust_ledger_code and name not in named:
            raise LedgerError(expected(f"--{what} {name} on the command line (or --trust-ledger-code) to import the "
                                       f"code this ledger names", f"a ledger naming {what} {name}"))


def load_recorded_controller(recorded: dict[str, Any], domain: Any, *, trust_model_code: bool = False,
                             what: str = "the campaign") -> LoadedController:
    """The controller a campaign recorded (its source and load options), refused unless its
    identity is still the recorded SHA-256 (replay, audit)."""
    from clearance.errors import LedgerError

    loaded = load_controller(recorded["spec"], domain, trust_model_code=trust_model_code,
                             vecnormalize=recorded.get("vecnormalize"))
    if not loaded.is_recorded(recorded["sha256"]):
        raise LedgerError(expected(f"the controller {what} ran (sha256 {recorded['sha256'][:12]}…)",
                                   f"{recorded['spec']} with sha256 {loaded.sha256[:12]}…"))
    match_forward(loaded, recorded)
    return loaded


def check_fits(loaded: LoadedController, domain: Any) -> None:
    """Refuse a controller whose observation or action size, or declared action space (discrete
    or continuous), does not fit the domain."""
    if loaded.declared is not None:
        obs_dim, act_dim, space = loaded.declared
        check_dims(loaded.name, obs_dim, act_dim, domain, space)
        return
    c = loaded.controller
    check_dims(loaded.name, getattr(c, "observation_dim", None), getattr(c, "action_dim", None), domain,
               declared_space(c))
    check_layout(loaded.name, c, domain)


def check_layout(name: str, controller: Any, domain: Any) -> None:
    """A policy on Dict observations reads them key by key in its own layout: the domain's
    must be the same keys, sizes and order (a vector of the same size is another controller)."""
    from clearance.domains.base import observation_layout

    mine, theirs = observation_layout(controller), observation_layout(domain)
    if mine is not None and mine != theirs:
        shown = ", ".join(f"{k}:{n}" for k, n in theirs) if theirs else f"a vector of {domain.observation_dim}"
        raise ControllerLoadError(expected(f"a controller for {domain.name}'s observations ({shown})",
                                           f"{name} taking {', '.join(f'{k}:{n}' for k, n in mine)}"))


def controller_space(source: str, domain: Any, trust_model_code: bool = False) -> dict[str, Any] | None:
    """The action space ``source`` declares, found without running its code in this process
    where possible: a built-in's class, an SB3 zip's (or RL Zoo folder's) ``action_space``
    field, an exported policy's output; user code is probed in a child. None when it
    declares only a size, or cannot be read (the load that follows says why)."""
    from clearance.errors import ClearanceError

    try:
        builtins = domain.builtin_controllers()
        if source in builtins:
            return declared_space(builtins[source])
        path, zip_path = Path(source), prefixed_path(source, "sb3", ".zip")
        if zip_path is None and path.is_dir() and not (path / "policy.json").exists() and checkpoint.is_zoo_run(path):
            zip_path = checkpoint.from_run_folder(path).zip
        if zip_path is not None:
            from clearance.policies.sb3 import discrete_n, open_sb3_zip

            kind, _, fields = open_sb3_zip(zip_path).space("action_space")
            return {"kind": "discrete", "n": discrete_n(fields) or 0, "dim": 0} if kind == "Discrete" else None
        if path.is_dir():
            return declared_space(load_exported(path))
        if runs_user_code(source, trust_model_code):
            from clearance.policies.isolated import probe

            return probe(load_controller_here, source, domain, trust_model_code).space
    except (ClearanceError, OSError, ValueError, TypeError):
        return None
    return None


def check_space(name: str, declared: dict[str, Any] | None, domain: Any) -> None:
    from clearance.domains.base import ActionSpace, action_space_of

    if declared is None:
        return
    mine, theirs = ActionSpace.from_json(declared), action_space_of(domain)
    if theirs is not None and (mine.kind != theirs.kind or (mine.kind == "discrete" and mine.n != theirs.n)):
        raise ControllerLoadError(expected(f"a controller for {theirs.describe()} actions ({domain.name})",
                                           f"{name} giving {mine.describe()}"))


def check_dims(name: str, obs_dim: Any, act_dim: Any, domain: Any, space: dict[str, Any] | None = None) -> None:
    check_space(name, space, domain)
    if obs_dim is not None and obs_dim != domain.observation_dim:
        raise ControllerLoadError(expected(f"a controller for {domain.observation_dim}-dimensional observations",
                                           f"{name} taking {obs_dim}"))
    if act_dim is not None and act_dim != domain.action_dim:
        raise ControllerLoadError(expected(f"a controller with {domain.action_dim}-dimensional actions",
                                           f"{name} giving {act_dim}"))
