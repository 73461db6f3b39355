"""Benchmark: validation throughput against SB3's evaluate_policy and the env-bound limit.

Three arms, in one run, on the same SB3 PPO checkpoint under ``nominal``:

1. ``clearance validate --fixed`` as a library call (2 workers, 32 envs each: the default for a network; the exported
   numpy policy read from the zip without unpickling);
2. SB3's ``evaluate_policy`` with one Gymnasium environment (``model.predict`` per step);
3. the env-bound limit: the same process layout (2 workers × 32 envs) stepping the same
   rollouts with a zero-cost controller. To keep the episodes identical (a constant action
   would crash within ~70 steps, and resets cost more than steps), the zero-cost
   controller *replays* the PPO's actions: a first pass records action by observation
   (bytes → action), the timed pass looks each row up in a dict (~1 µs a row, about what
   the numpy MLP costs on a batch of 32). A constant-action arm is printed too.

Two more arms (issue 12): a [400, 300] ReLU actor (a TD3/DDPG-sized MLP, seeded random
weights, evaluated by our numpy forward with one BLAS thread per worker) against the
built-in random controller, in the same layout: the goal is ≥ 0.85× the random
controller's steps/s (issue 25). Beside it, the same network with plain BLAS products: the
fastest any float64 forward pass can be on the machine, for comparison.

A sixth (issue 25): the same PPO as user code (``throughput_controllers:ppo``, a
``module:callable``), which runs in a controller process beside each worker and trades
observations and actions through shared memory: the goal is ≥ 0.85× the env-bound limit.

Steps/s is environment steps per wall-clock second; the mean episode length of each arm is
printed beside it (equal for arms 1 and 3 by construction).

    .venv/bin/python bench/throughput.py [--model models/ppo-1M.zip] [--rollouts 400] [--repeats 3] [--arms 400,random]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")


class ConstantController:
    """The other zero-cost controller: one constant action (episodes end sooner: more resets)."""

    observation_dim = 8
    action_dim = 2

    def act(self, observations, generators=None):
        return np.zeros((len(observations), 2))


class RecordingController:
    """Wraps a controller and remembers its action for every observation it saw."""

    def __init__(self, inner) -> None:
        self.inner, self.table = inner, {}

    def act(self, observations, generators=None):
        actions = self.inner.act(observations, generators)
        for o, a in zip(np.asarray(observations, dtype=np.float32), np.asarray(actions, dtype=np.float64)):
            self.table[o.tobytes()] = a
        return actions


class ReplayController:
    """Zero-cost controller: the recorded action of each observation (a dict lookup)."""

    observation_dim = 8
    action_dim = 2

    def __init__(self, table) -> None:
        self.table = table
        self.misses = 0

    def act(self, observations, generators=None):
        table = self.table
        out = np.empty((len(observations), 2))
        for j, o in enumerate(observations):
            a = table.get(o.tobytes())
            if a is None:
                self.misses += 1
                a = (0.0, 0.0)
            out[j] = a
        return out


def wide_policy():
    """A [400, 300] ReLU actor with tanh output (the shape of SB3's TD3/DDPG zoo policies)."""
    from clearance.policies.mlp import MLPPolicy

    rng = np.random.default_rng(0)
    sizes = [8, 400, 300, 2]
    layers = [(rng.normal(0, 1 / np.sqrt(i), (o, i)), np.zeros(o), "relu" if k < 2 else "identity")
              for k, (i, o) in enumerate(zip(sizes[:-1], sizes[1:]))]
    return MLPPolicy(layers, "tanh_scale", -np.ones(2), np.ones(2), name="mlp-400-300")


class PlainBlasMLP:
    """The same [400, 300] network with plain BLAS products (x @ W) and numpy's tanh: neither
    batch- nor CPU-independent, so never used for evidence — the reference for how fast any
    float64 forward pass can be here."""

    def __init__(self, policy) -> None:
        self.layers = [(w.w, b) for w, b in policy._weights]
        self.observation_dim, self.action_dim = policy.observation_dim, policy.action_dim

    def act(self, observations, generators=None):
        x = np.asarray(observations, dtype=np.float64)
        for k, (w, b) in enumerate(self.layers):
            x = x @ w + b
            if k < len(self.layers) - 1:
                np.maximum(x, 0.0, out=x)
        return np.tanh(x)


def random_controller():
    from clearance.domains import get_domain

    return get_domain().builtin_controllers()["random"]()


def find_model(path: str | None) -> Path:
    if path:
        return Path(path)
    zoo = sorted(Path("models").glob("ppo-*.zip"))
    if zoo:
        return zoo[0]
    # No zoo yet: train a small PPO so the benchmark still runs (its speed is what matters).
    import gymnasium as gym
    from stable_baselines3 import PPO

    out = Path(tempfile.mkdtemp()) / "ppo-bench.zip"
    PPO("MlpPolicy", gym.make("LunarLander-v3", continuous=True), n_steps=256, device="cpu", seed=0).learn(2048).save(out)
    return out


def run_validate(model: Path, rollouts: int, workers: int, controller=None, source: str | None = None,
                 batch_size: int | None = None) -> tuple[float, float]:
    from clearance.campaign import CampaignSettings, run_campaign
    from clearance.domains import get_domain, load_conditions
    from clearance.policies import load_controller
    from clearance.policies.base import LoadedController
    from clearance.stats import BayesianRule

    d = get_domain()
    loaded = load_controller(source or f"sb3:{model}", d)
    if controller is not None:
        if callable(controller):
            controller = controller(loaded.controller)
        loaded = LoadedController(controller, "replay", "0" * 64, "replay", "builtin")
    s = CampaignSettings(domain=d, controller=loaded, conditions=load_conditions(d, "nominal"), spec=d.default_spec(),
                         rule=BayesianRule(min_rollouts=min(30, rollouts), max_rollouts=rollouts), fixed=True,
                         workers=workers, batch_size=batch_size)  # None: the default users get (32 for a network)
    t0 = time.perf_counter()
    p = run_campaign(s).payload
    wall = time.perf_counter() - t0
    return p["steps"] / wall, p["steps"] / p["rollouts_computed"]


def record_actions(model: Path, rollouts: int, make_recorder) -> None:
    """The recording pass, in this process (campaign workers would keep the table to themselves):
    the same rollouts, seeds and batch layout as the timed arms."""
    from clearance.domains import get_domain, load_conditions
    from clearance.policies import load_controller
    from clearance.rollout.engine import RolloutTask, run_inline

    d = get_domain()
    recorder = make_recorder(load_controller(f"sb3:{model}", d).controller)
    task = RolloutTask(d, recorder, load_conditions(d, "nominal"), d.default_spec(), master_seed=0, batch_size=32)
    run_inline(task, range(rollouts))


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
    ap.add_argument("--arms", default="", help="only the arms whose names contain one of these comma-separated "
                    "words (e.g. '400,random'); the ratios of the arms run are printed")
    args = ap.parse_args()
    wanted = [w.strip() for w in args.arms.split(",") if w.strip()]
    model = find_model(args.model)
    print(f"model {model}, nominal conditions, {args.rollouts} rollouts per validate arm, "
          f"{args.eval_episodes} episodes for evaluate_policy, {args.repeats} repeats (median), "
          f"{os.cpu_count()} CPUs, Python {sys.version.split()[0]}")
    # Record the PPO's actions once, in this process, so forked workers inherit the table.
    recorder: list[RecordingController] = []

    def make_recorder(inner):
        recorder.append(RecordingController(inner))
        return recorder[0]

    record_actions(model, args.rollouts, make_recorder)
    replay = ReplayController(recorder[0].table)
    arms = {"validate --fixed": [], "evaluate_policy (1 env)": [], "env-bound limit": [],
            "env-bound, constant action": [], "module:callable (own process)": [], "[400, 300] MLP": [],
            "[400, 300] plain BLAS": [], "random controller": []}
    os.environ["CLEARANCE_BENCH_MODEL"] = str(model)
    wide = wide_policy()
    lengths = {k: [] for k in arms}
    for _ in range(args.repeats):
        for name, fn in (
            ("validate --fixed", lambda: run_validate(model, args.rollouts, args.workers)),
            ("evaluate_policy (1 env)", lambda: run_evaluate_policy(model, args.eval_episodes)),
            ("env-bound limit", lambda: run_validate(model, args.rollouts, args.workers, replay, batch_size=32)),
            ("env-bound, constant action", lambda: run_validate(model, args.rollouts, args.workers,
                                                                ConstantController(), batch_size=32)),
            ("module:callable (own process)", lambda: run_validate(model, args.rollouts, args.workers,
                                                                   source="throughput_controllers:ppo")),
            ("[400, 300] MLP", lambda: run_validate(model, args.rollouts, args.workers, wide, batch_size=32)),
            ("[400, 300] plain BLAS", lambda: run_validate(model, args.rollouts, args.workers, PlainBlasMLP(wide),
                                                          batch_size=32)),
            ("random controller", lambda: run_validate(model, args.rollouts, args.workers, random_controller(),
                                                      batch_size=32)),
        ):
            if wanted and not any(w in name for w in wanted):
                continue
            rate, length = fn()
            arms[name].append(rate)
            lengths[name].append(length)
    med = {k: statistics.median(v) if v else math.nan for k, v in arms.items()}
    for k in arms:
        if arms[k]:
            print(f"{k:26s} {med[k]:9.0f} steps/s   (mean episode length {statistics.median(lengths[k]):.0f})")
    ratios(med)


def ratios(med: dict[str, float]) -> None:
    """The goals' ratios of the medians (nan where an arm was not run)."""
    r_env = med["validate --fixed"] / med["env-bound limit"]
    r_eval = med["validate --fixed"] / med["evaluate_policy (1 env)"]
    print(f"validate / env-bound limit  = {r_env:.2f}x   (goal ≥ 0.85; the replay lookup costs about what the "
          "numpy MLP does, ~1 µs a row, so > 1 is possible)")
    r_proc = med["module:callable (own process)"] / med["env-bound limit"]
    print(f"module:callable / env-bound = {r_proc:.2f}x   (goal ≥ 0.85; the same PPO as user code, in a controller "
          "process beside each worker)")
    print(f"validate / constant action  = {med['validate --fixed'] / med['env-bound, constant action']:.2f}x   "
          "(other episodes: shorter, more resets)")
    print(f"validate / evaluate_policy  = {r_eval:.1f}x   (goal ≥ 6)")
    print(f"[400, 300] MLP / random     = {med['[400, 300] MLP'] / med['random controller']:.2f}x   (goal ≥ 0.85; "
          "portable: exact slice products)")
    print(f"plain BLAS / random         = {med['[400, 300] plain BLAS'] / med['random controller']:.2f}x   (the "
          "ceiling of any float64 forward pass here; not portable, not used for evidence)")


if __name__ == "__main__":
    main()
