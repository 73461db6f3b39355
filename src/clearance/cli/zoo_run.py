"""RL Baselines3 Zoo's way of naming a run: ``--algo ppo --env CartPole-v1 -f logs/ [--exp-id N]``.

RL Zoo writes run N of an algorithm on an environment to ``<folder>/<algo>/<env>_<N>``
(``rl_zoo3/utils.py``: ``get_latest_run_id``; N counts from 1, ``--exp-id 0`` means the
latest). ``validate`` accepts the same four options instead of ``--controller FOLDER``, and
without ``--domain`` validates on the domain of the run's environment id (its ``args.yml``:
``runs/run_domain.py``).
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from clearance.errors import InvalidInputError, expected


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
