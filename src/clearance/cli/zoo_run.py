"""RL Baselines3 Zoo's way of naming a run: ``--algo ppo --env CartPole-v1 -f logs/ [--exp-id N]``.

RL Zoo writes run N of an algorithm on an environment to ``<folder>/<algo>/<env>_<N>``
(``rl_zoo3/utils.py``: ``get_latest_run_id``; N counts from 1, ``--exp-id 0`` means the
latest). ``validate`` accepts the same four options instead of ``--controller FOLDER``, and
without ``--domain`` validates on the domain of the run's environment id (its ``args.yml``).
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path
from typing import Any

import numpy as np

from clearance.errors import InvalidInputError, expected

#: Gymnasium environment ids (any version, RL Zoo's older ones included) → clearance's domain.
DOMAINS = (("LunarLanderContinuous-", "lunar-lander"), ("LunarLander-", "lunar-lander"),
           ("CartPole-", "cart-pole"))


def add_zoo_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("an RL Zoo run, named as rl_zoo3 names it (instead of --controller)")
    g.add_argument("--algo", help="the algorithm folder (ppo, dqn, sac …)")
    g.add_argument("--env", help="the environment id of the run (CartPole-v1, LunarLander-v2 …)")
    g.add_argument("-f", "--folder", type=Path, help="RL Zoo's log folder (default logs)")
    g.add_argument("--exp-id", type=int, default=0, help="the run number (default 0: the latest)")


def run_folder(folder: Path, algo: str, env: str, exp_id: int = 0) -> Path:
    """``<folder>/<algo>/<env>_<N>``: run ``exp_id``, or the highest N when it is 0."""
    base = folder / algo
    if not base.is_dir():
        raise InvalidInputError(expected(f"an RL Zoo log folder holding {algo}/", f"{folder} without it"))
    runs = {int(m.group(1)): p for p in base.iterdir()
            if p.is_dir() and (m := re.fullmatch(re.escape(env) + r"_(\d+)", p.name))}
    if not runs:
        raise InvalidInputError(expected(f"a run {env}_N in {base}", "none"))
    if exp_id == 0:
        return runs[max(runs)]
    if exp_id not in runs:
        raise InvalidInputError(expected(f"--exp-id among {sorted(runs)} for {env} in {base}", exp_id))
    return runs[exp_id]


def resolve_zoo_options(args: argparse.Namespace) -> None:
    """Turn ``--algo/--env/-f/--exp-id`` into ``args.controller``; refuse half a run name."""
    named = [opt for opt, v in (("--algo", args.algo), ("--env", args.env)) if v]
    if not named and args.folder is None:
        if args.controller is None:
            raise InvalidInputError(expected("--controller SPEC, or --algo ALGO --env ENV_ID [-f logs]", "neither"))
        return
    if args.controller is not None:
        raise InvalidInputError(expected("either --controller or --algo/--env/-f", "both"))
    if len(named) != 2:
        raise InvalidInputError(expected("--algo and --env together (with -f logs/)", f"only {named or ['-f']}"))
    args.controller = str(run_folder(args.folder or Path("logs"), args.algo, args.env, args.exp_id))


def domain_of_env(env_id: str | None) -> str | None:
    """The built-in domain of a Gymnasium environment id, or None when clearance has none."""
    for prefix, domain in DOMAINS:
        if env_id and env_id.startswith(prefix):
            return domain
    return None


def _spaces_of_zip(zip_path: Path) -> tuple[int | None, str, int | None]:
    """(observation size, action kind, action size or n) an SB3 zip records, read without unpickling."""
    from clearance.policies.sb3 import discrete_n, open_sb3_zip

    z = open_sb3_zip(zip_path)
    _, obs_shape, _ = z.space("observation_space")
    kind, act_shape, fields = z.space("action_space")
    size = discrete_n(fields) if kind == "Discrete" else (int(act_shape[0]) if act_shape else None)
    obs = int(np.prod(obs_shape)) if obs_shape else None
    return obs, kind, size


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
        if (int(np.prod(env.observation_space.shape or ())), kind, size) == tuple(spaces):
            out.append(candidate)
        env.close()
    return out


def gym_domain_of_run(env_id: str, zip_path: Path) -> tuple[str, str | None]:
    """``gym:ID`` for a run of an environment clearance has no built-in domain for: the id itself
    when it builds with the run's spaces, else the newest version of it that does (RL Zoo's
    Hopper-v3 → Hopper-v5), with the line that says so; refused when no version fits."""
    from clearance._child import run_in_child

    spaces = _spaces_of_zip(zip_path)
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
