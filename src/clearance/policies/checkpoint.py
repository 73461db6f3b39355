"""An SB3 checkpoint with what it was trained behind: the zip, its statistics, RL Zoo's config.

RL Baselines3 Zoo saves a run as ``logs/<algo>/<Env>_<n>/``::

    <Env>.zip               the final model (best_model.zip beside it with an eval callback)
    <Env>/config.yml        the hyperparameters (normalize, frame_stack, policy_kwargs …)
    <Env>/args.yml          the command line (env, algo, seed …)
    <Env>/vecnormalize.pkl  VecNormalize's statistics, when normalize is on

A policy trained behind ``VecNormalize`` is another controller on raw observations, so a
checkpoint whose statistics exist but cannot be used is refused (exit 2) — never
validated raw. The same holds for config.yml's ``env_wrapper``: the wrappers in
:data:`ENV_WRAPPERS` are applied as RL Zoo applies them, those that leave what the policy
sees unchanged are named in :data:`TRANSPARENT_WRAPPERS`, and any other is refused with its
name (``--trust-model-code`` imports it and runs it in the controller process instead).
Everything read is part of the controller's identity.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from clearance.errors import ControllerLoadError, expected

STATISTICS = "vecnormalize.pkl"
CONFIG = "config.yml"
ARGS = "args.yml"
MAX_CONFIG_BYTES = 1 << 20


@dataclass
class Checkpoint:
    """The files of one SB3 checkpoint and the settings they give."""

    zip: Path
    statistics: Path | None = None
    config: Path | None = None
    args: Path | None = None
    env_id: str | None = None
    #: args.yml's ``gym_packages``: the modules imported to register ``env_id`` (highway_env).
    gym_packages: list[str] = field(default_factory=list)
    normalize: bool = False
    frame_stack: int = 0
    settings: dict[str, Any] = field(default_factory=dict)
    #: config.yml's ``env_wrapper``, innermost first: (dotted class name, keyword arguments).
    env_wrappers: list[tuple[str, dict[str, Any]]] = field(default_factory=list)

    @property
    def files(self) -> list[Path]:
        """Every file the controller is built from, in a fixed order (its identity)."""
        return [p for p in (self.zip, self.statistics, self.config, self.args) if p is not None]


def _yaml_loader() -> Any:
    import yaml

    class Loader(yaml.SafeLoader):
        """yaml's safe loader plus RL Zoo's ``!!python/object/apply:collections.OrderedDict``."""

    def ordered(loader: Any, node: Any) -> dict[str, Any]:
        (pairs,) = loader.construct_sequence(node, deep=True)
        return {str(k): v for k, v in pairs}

    Loader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", ordered)
    return Loader


#: A config.yml holds a few dozen settings: bounds on what its aliases expand to and its nesting,
#: so a "billion laughs" of 1 KB or a 200k-deep document is refused, not built.
MAX_YAML_NODES = 100_000
MAX_YAML_DEPTH = 64


def read_yaml(path: Path) -> dict[str, Any]:
    """A config.yml / args.yml as RL Zoo writes them (safe: no other Python tags), within bounds."""
    import yaml

    from clearance._files import read_input_text

    text = read_input_text(path, f"RL Zoo {path.name}", limit=MAX_CONFIG_BYTES, error=ControllerLoadError)
    loader = _yaml_loader()(text)
    try:
        node = loader.get_single_node()
        _check_yaml_size(node, path)
        value = loader.construct_document(node) if node is not None else None
    except RecursionError:
        raise ControllerLoadError(expected(f"a {path.name} nested at most {MAX_YAML_DEPTH} deep", str(path))) from None
    except (yaml.YAMLError, ValueError, TypeError) as exc:
        raise ControllerLoadError(expected(f"a readable RL Zoo {path.name}",
                                           f"{path} ({exc.__class__.__name__}: {str(exc)[:120]})")) from None
    finally:
        loader.dispose()
    if not isinstance(value, dict):
        raise ControllerLoadError(expected(f"a mapping in {path}", type(value).__name__))
    return value


def _check_yaml_size(root: Any, path: Path) -> None:
    """Refuse a document whose aliases expand past ``MAX_YAML_NODES`` nodes or whose nesting passes
    ``MAX_YAML_DEPTH``: sizes are counted once per node (memoised), iteratively (no recursion)."""
    if root is None:
        return
    size: dict[int, int] = {}
    stack: list[tuple[Any, int, bool]] = [(root, 1, False)]
    while stack:
        node, depth, done = stack.pop()
        if depth > MAX_YAML_DEPTH:
            raise ControllerLoadError(expected(f"a {path.name} nested at most {MAX_YAML_DEPTH} deep", str(path)))
        children = [c for pair in node.value for c in (pair if isinstance(pair, tuple) else (pair,))] \
            if isinstance(node.value, list) else []
        if done:
            size[id(node)] = 1 + sum(size[id(c)] for c in children)
            if size[id(node)] > MAX_YAML_NODES:
                raise ControllerLoadError(expected(f"a {path.name} of at most {MAX_YAML_NODES:,} values once its "
                                                   "aliases are expanded", str(path)))
        elif id(node) not in size:
            stack.append((node, depth, True))
            stack.extend((c, depth + 1, False) for c in children if id(c) not in size)


def _normalize_obs(value: Any, where: Path) -> bool:
    """Whether config.yml's ``normalize`` normalizes observations: a bool, or RL Zoo's
    ``"dict(norm_obs=True, norm_reward=False)"`` / ``"{'norm_obs': …}"`` text."""
    if value is None or isinstance(value, bool):
        return bool(value)
    if isinstance(value, dict):
        return _norm_obs(value, where)
    if isinstance(value, str):
        try:
            parsed = _literal_or_dict_call(value.strip())
        except (ValueError, SyntaxError, TypeError, RecursionError):
            raise ControllerLoadError(expected("normalize: true/false or dict(norm_obs=…)", f"{value!r} in {where}")) from None
        if isinstance(parsed, dict):
            return _norm_obs(parsed, where)
        if isinstance(parsed, bool):
            return parsed
    raise ControllerLoadError(expected("normalize: true/false or dict(norm_obs=…)", f"{value!r} in {where}"))


def _literal_or_dict_call(text: str) -> Any:
    """A Python literal, or RL Zoo's ``dict(key=literal, …)`` as the mapping it builds (no code runs)."""
    node = ast.parse(text, mode="eval").body
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" and not node.args:
        return {kw.arg: ast.literal_eval(kw.value) for kw in node.keywords if kw.arg is not None}
    return ast.literal_eval(node)


def _norm_obs(table: dict, where: Any) -> bool:
    value = table.get("norm_obs", True)
    if not isinstance(value, bool):
        raise ControllerLoadError(expected(f"norm_obs to be true or false in {where}", repr(value)[:60]))
    return value


def is_zoo_run(directory: Path) -> bool:
    """A directory laid out as an RL Zoo run (a zip beside a folder holding config.yml)."""
    return directory.is_dir() and any(p.suffix == ".zip" for p in directory.iterdir()) and \
        any((d / CONFIG).is_file() for d in directory.iterdir() if d.is_dir())


def _settings_folder(directory: Path, stem: str) -> Path | None:
    """``<Env>/`` beside the zip: the one named as the zip, else the single one with config.yml."""
    if stem and (directory / stem).is_dir():
        return directory / stem
    found = [d for d in sorted(directory.iterdir()) if d.is_dir() and ((d / CONFIG).is_file() or (d / STATISTICS).is_file())]
    return found[0] if len(found) == 1 else None


def from_zip(zip_path: Path, statistics: Path | None = None) -> Checkpoint:
    """The checkpoint of ``zip_path``: statistics and config where RL Zoo puts them (or ``statistics``)."""
    directory = zip_path.parent
    folder = _settings_folder(directory, zip_path.stem)
    ck = Checkpoint(zip=zip_path)
    if folder is not None and (folder / CONFIG).is_file():
        ck.config = folder / CONFIG
        ck.settings = read_yaml(ck.config)
        ck.normalize = _normalize_obs(ck.settings.get("normalize"), ck.config)
        ck.frame_stack = _frame_stack(ck.settings.get("frame_stack"), ck.config)
        ck.env_wrappers = env_wrappers(ck.settings.get("env_wrapper"), ck.config)
        if (folder / ARGS).is_file():
            ck.args = folder / ARGS
            args = read_yaml(ck.args)
            env = args.get("env")
            ck.env_id = str(env) if env is not None else None
            packages = args.get("gym_packages") or []
            ck.gym_packages = [str(m) for m in packages] if isinstance(packages, list) else []
    if statistics is not None:
        if not statistics.is_file():
            raise ControllerLoadError(expected("an existing --vecnormalize file", str(statistics)))
        ck.statistics = statistics
    else:
        candidates = ([folder / STATISTICS] if folder else []) + [directory / STATISTICS]
        ck.statistics = next((p for p in candidates if p.is_file()), None)
    if ck.normalize and ck.statistics is None:
        raise ControllerLoadError(expected(f"{STATISTICS} beside a checkpoint trained with normalize (in {ck.config})",
                                           "no statistics file: the policy would be validated on raw observations"))
    return ck


#: The env wrappers clearance applies itself, by the names RL Zoo's config.yml gives them
#: (sb3-contrib's module path and its package's re-export).
ENV_WRAPPERS = {
    "sb3_contrib.common.wrappers.TimeFeatureWrapper": "time_feature",
    "sb3_contrib.common.wrappers.time_feature.TimeFeatureWrapper": "time_feature",
    "rl_zoo3.wrappers.FrameSkip": "frame_skip",
    "utils.wrappers.FrameSkip": "frame_skip",  # RL Zoo before it was a package
}
#: Wrappers that change nothing a policy sees or does at evaluation (statistics bookkeeping).
TRANSPARENT_WRAPPERS = frozenset({"stable_baselines3.common.monitor.Monitor"})


def env_wrappers(value: Any, where: Path) -> list[tuple[str, dict[str, Any]]]:
    """config.yml's ``env_wrapper`` as RL Zoo reads it: a class name, or a list of class names
    and one-key mappings ``{name: {keyword: value}}``, innermost first."""
    if value is None:
        return []
    items = value if isinstance(value, list) else [value]
    out: list[tuple[str, dict[str, Any]]] = []
    for item in items:
        if isinstance(item, str):
            out.append((item, {}))
        elif isinstance(item, dict) and len(item) == 1:
            (name, kwargs), = item.items()
            if not isinstance(kwargs, (dict, type(None))):
                raise ControllerLoadError(expected(f"keyword arguments of {name} as a mapping",
                                                   f"{type(kwargs).__name__} in {where}"))
            out.append((str(name), dict(kwargs or {})))
        else:
            raise ControllerLoadError(expected("env_wrapper: a class name or a list of names and {name: kwargs}",
                                               f"{repr(item)[:60]} in {where}"))
    return out


def observation_change(ck: Checkpoint) -> int | None:
    """How many components the env wrappers add to what the environment observes (a time
    feature: one); None when a wrapper clearance does not know may change it any way."""
    added = 0
    for name, _ in ck.env_wrappers:
        if ENV_WRAPPERS.get(name) == "time_feature":
            added += 1
        elif name not in TRANSPARENT_WRAPPERS and ENV_WRAPPERS.get(name) != "frame_skip":
            return None
    return added


def _frame_stack(value: Any, where: Path) -> int:
    if value in (None, False, 0, 1):
        return 0
    if isinstance(value, int) and not isinstance(value, bool) and 1 < value <= 64:
        return value
    raise ControllerLoadError(expected("frame_stack: an integer from 2 to 64", f"{value!r} in {where}"))


def from_run_folder(directory: Path) -> Checkpoint:
    """The checkpoint of an RL Zoo run folder: ``<Env>.zip`` (the final model), else best_model.zip."""
    folder = _settings_folder(directory, "")
    zips = sorted(p for p in directory.iterdir() if p.suffix == ".zip")
    named = [p for p in zips if folder is not None and p.stem == folder.name]
    best = [p for p in zips if p.name == "best_model.zip"]
    options = named or best or (zips if len(zips) == 1 else [])
    if not options:
        raise ControllerLoadError(expected("an RL Zoo run folder with <Env>.zip or best_model.zip",
                                           f"{directory} holding {[p.name for p in zips][:4]}"))
    return from_zip(options[0])


def build_controller(ck: Checkpoint, *, trust_model_code: bool, domain: Any) -> Any:
    """The controller of ``ck``: the policy behind its frame stack, observation statistics and env wrappers."""
    from clearance.policies.wrappers import FrameStack, NormalizeObservations

    if trust_model_code:
        from clearance.policies.sb3_trusted import TrustedSB3Controller

        policy: Any = TrustedSB3Controller(ck.zip, domain)
    else:
        from clearance.policies.sb3 import read_sb3_zip

        policy = read_sb3_zip(ck.zip)
    frame_dim = getattr(policy, "observation_dim", None)
    if callable(getattr(policy, "read_as", None)):  # a pixel policy: the domain's images, stacked as RL Zoo stacks them
        shape = getattr(domain, "observation_shape", None)
        if shape is not None:
            policy.read_as(shape, ck.frame_stack or 1)
    if ck.frame_stack:
        if frame_dim is None or frame_dim % ck.frame_stack:
            raise ControllerLoadError(expected(f"a policy taking frame_stack × frame observations ({ck.frame_stack} × …)",
                                               f"{frame_dim}"))
        frame_dim //= ck.frame_stack
        policy = FrameStack(policy, ck.frame_stack, frame_dim)
    if ck.statistics is not None:
        from clearance.policies.vecnormalize import read_statistics

        stats = read_statistics(ck.statistics, trust_model_code=trust_model_code,
                                layout=getattr(policy, "observation_layout", None))
        if stats.norm_obs:
            if frame_dim is not None and stats.mean.shape[0] != frame_dim:
                raise ControllerLoadError(expected(f"statistics of the policy's {frame_dim}-dimensional observations",
                                                   f"{stats.mean.shape[0]} in {ck.statistics}"))
            policy = NormalizeObservations(policy, stats.mean, stats.var, stats.epsilon, stats.clip_obs,
                                           stats.normalized)
    for name, kwargs in reversed(ck.env_wrappers):  # the innermost wrapper sees the environment's observations
        policy = _env_wrapper(name, kwargs, policy, ck, domain, trust_model_code)
    return policy


def _env_wrapper(name: str, kwargs: dict[str, Any], policy: Any, ck: Checkpoint, domain: Any,
                 trust_model_code: bool) -> Any:
    """``policy`` behind config.yml's env wrapper ``name``, as RL Zoo builds it: one of
    :data:`ENV_WRAPPERS` here, a transparent one unchanged, any other imported under
    ``--trust-model-code`` (and refused, named, without it — never silently left out)."""
    from clearance.policies.wrappers import ActionRepeat, TimeFeature

    if name in TRANSPARENT_WRAPPERS:
        return policy
    if ENV_WRAPPERS.get(name) == "frame_skip":
        skip = kwargs.get("skip", 4)
        if set(kwargs) - {"skip"} or isinstance(skip, bool) or not isinstance(skip, int) or not 1 <= skip <= 1000:
            raise ControllerLoadError(expected("FrameSkip's one keyword, skip: an integer from 1 to 1000",
                                               f"{kwargs} in {ck.config}"))
        return ActionRepeat(policy, skip)
    if ENV_WRAPPERS.get(name) == "time_feature":
        unknown = sorted(set(kwargs) - {"max_steps", "test_mode"})
        if unknown:
            raise ControllerLoadError(expected("TimeFeatureWrapper's keywords max_steps and test_mode",
                                               f"{unknown[0]} in {ck.config}"))
        # As the wrapper: the environment's registered time limit, else its max_steps (1000).
        steps = getattr(domain, "max_episode_steps", None) or kwargs.get("max_steps", 1000)
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
            raise ControllerLoadError(expected("TimeFeatureWrapper's max_steps: a positive integer",
                                               f"{steps!r} in {ck.config}"))
        try:
            return TimeFeature(policy, steps, getattr(domain, "observation_dtype", None) or "float32",
                               bool(kwargs.get("test_mode", False)))
        except ValueError as exc:
            raise ControllerLoadError(expected(f"a policy {name} can feed", f"{exc} ({ck.zip.name})")) from None
    if trust_model_code:
        from clearance.policies.imported_wrapper import ImportedEnvWrapper

        return ImportedEnvWrapper(name, kwargs, policy, domain)
    raise ControllerLoadError(expected(
        f"an env_wrapper clearance applies ({', '.join(sorted({n.rpartition('.')[2] for n in ENV_WRAPPERS}))}; "
        f"{', '.join(sorted(n.rpartition('.')[2] for n in TRANSPARENT_WRAPPERS))} changes nothing) or "
        "--trust-model-code to import it", f"{name} in {ck.config}: the policy was trained behind it"))
