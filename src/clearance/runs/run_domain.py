"""The domain a controller source was trained on, read from what it carries (no ``--domain``).

An RL Zoo run folder names its environment (``args.yml``): it validates on clearance's built-in
domain of that environment (the lander, cart-pole), else on ``gym:ID`` — or the newest version
of it whose spaces agree (RL Zoo's Hopper-v3 → Hopper-v5). A bare SB3 zip names no environment,
only its spaces: one that fits the lander validates there (the reference testbed); any other is
refused with the ``--domain`` choices, never sent to a domain it cannot fit.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from clearance.errors import InvalidInputError, expected

#: Gymnasium environment ids (any version, RL Zoo's older ones included) → clearance's domain.
DOMAINS = (("LunarLanderContinuous-", "lunar-lander"), ("LunarLander-", "lunar-lander"),
           ("CartPole-", "cart-pole"))


def domain_of_env(env_id: str | None) -> str | None:
    """The built-in domain of a Gymnasium environment id, or None when clearance has none."""
    for prefix, domain in DOMAINS:
        if env_id and env_id.startswith(prefix):
            return domain
    return None


def domain_of_training_env(env_id: str | None) -> str | None:
    """The domain a model trained on Gymnasium's ``env_id`` validates on: clearance's built-in one
    (None for the lander: the default, whose discrete twin a discrete model then gets), else
    ``gym:ENV_ID``; None when the id is unknown."""
    name = domain_of_env(env_id)
    if name == "lunar-lander" or not env_id:
        return None
    return name or f"gym:{env_id}"


def _spaces_of_zip(zip_path: Path) -> tuple[int | None, str, int | None]:
    """(observation size, action kind, action size or n) an SB3 zip records, read without
    unpickling (of Dict observations, their components together)."""
    from clearance.policies.sb3 import dict_layout, discrete_n, open_sb3_zip

    z = open_sb3_zip(zip_path)
    obs_kind, obs_shape, _ = z.space("observation_space")
    kind, act_shape, fields = z.space("action_space")
    size = discrete_n(fields) if kind == "Discrete" else (int(act_shape[0]) if act_shape else None)
    obs = sum(n for _, n in dict_layout(z)) if obs_kind == "Dict" else int(np.prod(obs_shape)) if obs_shape else None
    return obs, kind, size


def _observation_size(space: Any) -> int:
    """Components of a Box, or of a Dict's Boxes together (as the gym domain flattens them)."""
    if type(space).__name__ == "Dict":
        return sum(_observation_size(sub) for sub in space.spaces.values())
    return int(np.prod(space.shape or ()))


def _matching_version(env_id: str, spaces: tuple[int | None, str, int | None]) -> list[str]:
    """In a child (an environment's code is not the gate's): the ids, newest first, among env_id
    and the registered versions of its name, that build and have the run's spaces."""
    import gymnasium as gym

    name = env_id.rpartition("-v")[0]
    versions = sorted((k for k in gym.envs.registry if k.rpartition("-v")[0] == name),
                      key=lambda k: int(k.rpartition("-v")[2]) if k.rpartition("-v")[2].isdigit() else -1,
                      reverse=True)
    out = []
    for candidate in dict.fromkeys([env_id, *versions]):
        try:
            env = gym.make(candidate)
        except Exception:  # noqa: BLE001 - not registered, or a missing extra (mujoco-py for Hopper-v3)
            continue
        act: Any = env.action_space
        kind = type(act).__name__
        size = int(act.n) if kind == "Discrete" else int(np.prod(act.shape or ())) if kind == "Box" else None
        if (spaces[0] is None or _observation_size(env.observation_space) == spaces[0]) and (kind, size) == \
                tuple(spaces[1:]):
            out.append(candidate)
        env.close()
    return out


def gym_domain_of_run(env_id: str, zip_path: Path, added: int | None = 0) -> tuple[str, str | None]:
    """``gym:ID`` for a run of an environment clearance has no built-in domain for: the id itself
    when it builds with the run's spaces, else the newest version of it that does (RL Zoo's
    Hopper-v3 → Hopper-v5), with the line that says so; refused when no version fits.
    ``added``: the components the run's env wrappers add to the observations (None: unknown)."""
    from clearance._child import run_in_child

    obs, kind, size = _spaces_of_zip(zip_path)
    spaces = (None if added is None or obs is None else obs - added, kind, size)
    found = run_in_child(_matching_version, env_id, list(spaces), what=f"the Gymnasium versions of {env_id}",
                         timeout=120.0)
    if not found:
        raise InvalidInputError(expected(f"a Gymnasium environment {env_id.rpartition('-v')[0]}-vN that builds with the "
                                         f"run's spaces (observations {spaces[0]}, {spaces[1]} actions {spaces[2]})",
                                         f"none for {env_id} (--domain chooses one)"))
    chosen = found[0] if env_id not in found else env_id
    note = None if chosen == env_id else (f"{env_id} (the run's environment) is validated as {chosen}, the newest "
                                          "version Gymnasium builds here, with the same spaces")
    return f"gym:{chosen}", note


def domain_of_source(source: str, notes: Callable[[str], None] | None = None) -> str | None:
    """The domain ``source`` says it was trained on, or None (the default domain applies)."""
    from clearance.errors import ControllerLoadError
    from clearance.policies import checkpoint
    from clearance.policies.source import ControllerSource

    try:
        parsed = ControllerSource.parse(source)
    except ControllerLoadError:
        return None  # names nothing: the load that follows says so
    if parsed.zip is not None:
        return _domain_of_bare_zip(source, parsed.zip)
    if parsed.kind != "zoo_run":
        return None
    path = Path(source)
    try:
        run = checkpoint.from_run_folder(path)
    except InvalidInputError:
        return None  # the load that follows says what is wrong with the folder
    env_id = run.env_id
    name = domain_of_env(env_id)
    if name is None and env_id:
        if len(run.gym_packages) == 1 and ":" not in env_id:  # RL Zoo imported it to register the id
            env_id = f"{run.gym_packages[0]}:{env_id}"
        gym_name, note = gym_domain_of_run(env_id, run.zip, checkpoint.observation_change(run))
        if note and notes is not None:
            notes(note)
        return gym_name
    from clearance.domains import get_domain

    current = getattr(get_domain(name), "env_id", None) if name else None
    if name and current and env_id and env_id.rpartition("-")[0] + "-" != current.rpartition("-")[0] + "-":
        current = None  # LunarLanderContinuous-v2 is LunarLander-v3's continuous variant: no line
    if name and current and env_id != current and notes is not None:
        notes(f"{env_id} (the run's environment) is validated as {current}, the version Gymnasium has now "
              f"(domain {name})")
    return name


def _domain_of_bare_zip(source: str, zip_path: Path) -> str | None:
    """A zip that fits the lander's observations validates there; any other names ``--domain``."""
    from clearance.domains import get_domain
    from clearance.domains.base import action_space_of
    from clearance.domains.registry import in_process_domains

    if not zip_path.is_file():
        return None  # the load says so
    try:
        obs, kind, size = _spaces_of_zip(zip_path)
    except (InvalidInputError, OSError, ValueError, KeyError):
        return None  # the load says what is wrong with the file
    if obs is None or obs == get_domain("lunar-lander").observation_dim:
        return None
    fits = []
    for name in in_process_domains():
        d = get_domain(name)
        space = action_space_of(d)
        if d.observation_dim == obs and space is not None and (space.kind, space.n or space.dim) == (kind.lower(), size):
            fits.append(name)
    choices = " or ".join(f"--domain {n}" for n in fits) or "--domain gym:ENV_ID (the environment it was trained on)"
    raise InvalidInputError(expected(f"--domain for {source}: an SB3 zip names no environment, and its spaces "
                                     f"(observations {obs}, {kind} actions {size}) are not the lander's; "
                                     f"{choices}" + (" or --domain gym:ENV_ID" if fits else ""), "no --domain"))
