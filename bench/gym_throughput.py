"""Benchmark: ``--domain gym:ENV_ID`` against a plain Gymnasium loop and SB3's evaluate_policy (issue 22).

For gym:CartPole-v1 and (with the mujoco extra) gym:Hopper-v5, in one run:

1. clearance's env-bound rate: ``validate --fixed`` of a near-zero-cost deterministic policy
   (CartPole: push toward the fall, episodes of hundreds of steps; Hopper: a fixed torque
   pattern), 2 workers, batch 32, setup included;
2. a plain Gymnasium loop over *the same episodes* — ``env.reset(seed=<rollout i's seed>)``,
   the same policy, one call a step — in 2 forked processes, half the episodes each;
3. an untrained SB3 PPO of the environment, saved and validated as ``sb3:ZIP`` (numpy
   forward), against SB3's ``evaluate_policy`` with one environment on the same model.

Goals: (1) ≥ 0.85× (2) and (3) ≥ 6× evaluate_policy.

    .venv/bin/python bench/gym_throughput.py [--rollouts 200] [--repeats 3]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def balance(obs: np.ndarray) -> np.ndarray:
    """CartPole: push toward where the pole falls (episodes of hundreds of steps); Hopper: a fixed
    gentle torque pattern. Costs a few numpy operations a batch (or a step, in the plain loop)."""
    if obs.shape[1] == 4:
        return (obs[:, 2] + 0.5 * obs[:, 3] > 0).astype(np.float64)[:, None]
    return np.tile([0.3, -0.2, 0.1], (len(obs), 1))


class Policy:
    """The same policy as a clearance controller (one call a batch)."""

    def act(self, observations, generators=None):
        return balance(np.asarray(observations, dtype=np.float64))


#: Keywords of gymnasium.make for every arm: Hopper's episodes last their 1,000 steps (as a trained
#: agent's do) instead of ending at the first unhealthy state of an untrained one.
MAKE = {"Hopper-v5": {"terminate_when_unhealthy": False}}


def clearance_rate(env_id: str, rollouts: int, controller=None, source: str | None = None) -> float:
    from clearance.campaign import CampaignSettings, run_campaign
    from clearance.conditions import ConditionDistribution, Fixed
    from clearance.domains import get_domain, load_conditions
    from clearance.policies import load_controller
    from clearance.policies.base import LoadedController
    from clearance.safety import Constraint, SafetySpec
    from clearance.stats import BayesianRule

    d = get_domain(f"gym:{env_id}")
    loaded = load_controller(source, d) if source else LoadedController(controller, "constant", "0" * 64, "c", "builtin")
    spec = SafetySpec("any", (Constraint("len", "length", "min", 0.0),))
    made = {f"make.{k}": Fixed(v) for k, v in MAKE.get(env_id, {}).items()}
    conditions = d.resolve_conditions(ConditionDistribution("bench", made)) if made else load_conditions(d, "nominal")
    s = CampaignSettings(domain=d, controller=loaded, conditions=conditions, spec=spec,
                         rule=BayesianRule(min_rollouts=min(30, rollouts), max_rollouts=rollouts), fixed=True,
                         workers=2, batch_size=32, domain_ref=f"gym:{env_id}")
    t0 = time.perf_counter()
    p = run_campaign(s).payload
    return p["steps"] / (time.perf_counter() - t0)


def _plain(args: tuple[str, list[int]]) -> int:
    import gymnasium as gym

    env_id, seeds = args
    env = gym.make(env_id, **MAKE.get(env_id, {}))
    discrete = type(env.action_space).__name__ == "Discrete"
    steps = 0
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            a = balance(np.asarray(obs, dtype=np.float32)[None, :].astype(np.float64))[0]
            obs, _, term, trunc, _ = env.step(int(a[0]) if discrete else a.astype(np.float32))
            steps, done = steps + 1, term or trunc
    return steps


def plain_rate(env_id: str, rollouts: int) -> float:
    from clearance.rollout.seeds import rollout_seeds

    seeds = [rollout_seeds(0, i).env_seed for i in range(rollouts)]
    t0 = time.perf_counter()
    with mp.get_context("fork").Pool(2) as pool:
        steps = sum(pool.map(_plain, [(env_id, seeds[0::2]), (env_id, seeds[1::2])]))
    return steps / (time.perf_counter() - t0)


def evaluate_policy_rate(model, env_id: str, episodes: int) -> float:
    import gymnasium as gym
    from stable_baselines3.common.evaluation import evaluate_policy

    env = gym.make(env_id, **MAKE.get(env_id, {}))
    t0 = time.perf_counter()
    _, lengths = evaluate_policy(model, env, n_eval_episodes=episodes, deterministic=True, return_episode_rewards=True)
    return sum(lengths) / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rollouts", type=int, default=200)
    ap.add_argument("--episodes", type=int, default=20, help="episodes for evaluate_policy")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    import warnings

    warnings.filterwarnings("ignore")
    from stable_baselines3 import PPO

    envs = ["CartPole-v1"]
    try:
        import mujoco  # noqa: F401

        envs.append("Hopper-v5")
    except ImportError:
        print("(no mujoco: pip install 'clearance[mujoco]' for the Hopper arm)")
    print(f"{args.rollouts} rollouts per arm, {args.repeats} repeats (median), {os.cpu_count()} CPUs, "
          f"Python {sys.version.split()[0]}")
    for env_id in envs:
        import gymnasium as gym

        probe = gym.make(env_id, **MAKE.get(env_id, {}))
        model = PPO("MlpPolicy", probe, seed=0, device="cpu")
        path = Path(tempfile.mkdtemp()) / f"ppo-{env_id}.zip"
        model.save(path)
        arms: dict[str, list[float]] = {"clearance, same policy": [], "plain Gymnasium loop": [],
                                        "clearance, sb3 zip": [], "evaluate_policy": []}
        for _ in range(args.repeats):
            arms["clearance, same policy"].append(clearance_rate(env_id, args.rollouts, Policy()))
            arms["plain Gymnasium loop"].append(plain_rate(env_id, args.rollouts))
            arms["clearance, sb3 zip"].append(clearance_rate(env_id, args.rollouts, source=f"sb3:{path}"))
            arms["evaluate_policy"].append(evaluate_policy_rate(model, env_id, args.episodes))
        med = {k: statistics.median(v) for k, v in arms.items()}
        print(f"\ngym:{env_id}")
        for k, v in med.items():
            print(f"  {k:28s} {v:9.0f} steps/s")
        print(f"  env-bound / plain loop   = {med['clearance, same policy'] / med['plain Gymnasium loop']:.2f}x"
              "   (goal ≥ 0.85)")
        print(f"  sb3 zip / evaluate_policy = {med['clearance, sb3 zip'] / med['evaluate_policy']:.1f}x   (goal ≥ 6)")


if __name__ == "__main__":
    main()
