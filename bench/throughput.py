"""Benchmark: validation throughput against SB3's evaluate_policy and the env-bound limit.

Three arms, in one run, on the same SB3 PPO checkpoint under ``nominal``:

1. ``clearance validate --fixed`` as a library call (2 workers, 16 envs each, the exported
   numpy policy read from the zip without unpickling);
2. SB3's ``evaluate_policy`` with one Gymnasium environment (``model.predict`` per step);
3. the env-bound limit: the same process layout (2 workers × 16 envs) stepping the
   environment with a zero-cost controller (a constant action).

Steps/s is environment steps per wall-clock second. Episode lengths differ between arms
(a constant action crashes sooner, and resets cost more than steps), so the mean
episode length of each arm is printed beside it.

    .venv/bin/python bench/throughput.py [--model models/ppo-1M.zip] [--rollouts 400] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")


class ConstantController:
    observation_dim = 8
    action_dim = 2

    def act(self, observations, generators=None):
        return np.zeros((len(observations), 2))


def find_model(path: str | None) -> Path:
    if path:
        return Path(path)
    zoo = sorted(Path("models").glob("ppo-*.zip"))
    if zoo:
        return zoo[0]
    # No zoo yet: train a small PPO so the benchmark still runs (its speed is what matters).
    from stable_baselines3 import PPO
    import gymnasium as gym

    out = Path(tempfile.mkdtemp()) / "ppo-bench.zip"
    PPO("MlpPolicy", gym.make("LunarLander-v3", continuous=True), n_steps=256, device="cpu", seed=0).learn(2048).save(out)
    return out


def run_validate(model: Path, rollouts: int, workers: int, controller=None) -> tuple[float, float]:
    from clearance.domains import get_domain, load_conditions
    from clearance.policies import load_controller
    from clearance.policies.base import LoadedController
    from clearance.stats import BayesianRule
    from clearance.validate import CampaignSettings, run_campaign

    d = get_domain()
    loaded = load_controller(f"sb3:{model}", d)
    if controller is not None:
        loaded = LoadedController(controller, "constant", "0" * 64, "constant", "builtin")
    s = CampaignSettings(domain=d, controller=loaded, conditions=load_conditions(d, "nominal"), spec=d.default_spec(),
                         rule=BayesianRule(min_rollouts=min(30, rollouts), max_rollouts=rollouts), fixed=True,
                         workers=workers, batch_size=16)
    t0 = time.perf_counter()
    p = run_campaign(s).payload
    wall = time.perf_counter() - t0
    return p["steps"] / wall, p["steps"] / p["rollouts_computed"]


def run_evaluate_policy(model_path: Path, episodes: int) -> tuple[float, float]:
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.evaluation import evaluate_policy

    torch.set_num_threads(1)
    model = PPO.load(str(model_path), device="cpu")
    env = gym.make("LunarLander-v3", continuous=True)
    t0 = time.perf_counter()
    _, lengths = evaluate_policy(model, env, n_eval_episodes=episodes, deterministic=True, return_episode_rewards=True)
    wall = time.perf_counter() - t0
    return sum(lengths) / wall, float(np.mean(lengths))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", help="SB3 PPO zip (default: the first models/ppo-*.zip)")
    ap.add_argument("--rollouts", type=int, default=400)
    ap.add_argument("--eval-episodes", type=int, default=40)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    model = find_model(args.model)
    print(f"model {model}, nominal conditions, {args.rollouts} rollouts per validate arm, "
          f"{args.eval_episodes} episodes for evaluate_policy, {args.repeats} repeats (median), "
          f"{os.cpu_count()} CPUs, Python {sys.version.split()[0]}")
    arms = {"validate --fixed": [], "evaluate_policy (1 env)": [], "env-bound limit": []}
    lengths = {k: [] for k in arms}
    for _ in range(args.repeats):
        for name, fn in (
            ("validate --fixed", lambda: run_validate(model, args.rollouts, args.workers)),
            ("evaluate_policy (1 env)", lambda: run_evaluate_policy(model, args.eval_episodes)),
            ("env-bound limit", lambda: run_validate(model, args.rollouts, args.workers, ConstantController())),
        ):
            rate, length = fn()
            arms[name].append(rate)
            lengths[name].append(length)
    med = {k: statistics.median(v) for k, v in arms.items()}
    for k in arms:
        print(f"{k:26s} {med[k]:9.0f} steps/s   (mean episode length {statistics.median(lengths[k]):.0f})")
    r_env = med["validate --fixed"] / med["env-bound limit"]
    r_eval = med["validate --fixed"] / med["evaluate_policy (1 env)"]
    print(f"validate / env-bound limit  = {r_env:.2f}x   (goal ≥ 0.85)")
    print(f"validate / evaluate_policy  = {r_eval:.1f}x   (goal ≥ 6)")


if __name__ == "__main__":
    main()
