"""Benchmark: the agents issue 38 admits, against SB3's own evaluation loop on the same seeds.

For each agent (RL Zoo run folders trained here by ``rl_zoo3`` in a side venv, in ``models/zoo``):

- **agreement**: ``clearance validate --fixed`` (the policy read without unpickling, the
  wrappers and statistics applied by clearance) against SB3's loop on the environment each row
  recorded — ``env.reset(seed=<row's env seed>)``, sb3-contrib's ``TimeFeatureWrapper`` and
  SB3's ``VecNormalize`` where the run has them, ``model.predict(obs, deterministic=True)`` each
  step: rows whose verdict (safe or not) and length agree, and the largest difference of return;
- **throughput**: environment steps per second of each, medians of ``--repeats`` runs (clearance
  with ``--workers`` workers; SB3's loop in one process, one environment, as ``evaluate_policy``).

    .venv/bin/python bench/agents.py [--rollouts 60] [--repeats 3] [--workers 2] [--agents pendulum,goalpoint]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import clearance  # noqa: E402
from tests.fakes import env_seed_of  # noqa: E402

AGENTS = {
    # name: (run folder, spec, gymnasium id, what it is)
    "pendulum": (ROOT / "models/zoo/tqc/Pendulum-v1_1", "example:pendulum", "Pendulum-v1",
                 "TQC behind TimeFeatureWrapper (Box)"),
    "goalpoint": (ROOT / "models/zoo/tqc/GoalPoint-v0_1", "example:goal_reaching", "tests.domains.goal_envs:GoalPoint-v0",
                  "TQC + HER, MultiInputPolicy, per-key VecNormalize (Dict)"),
    "parking": (ROOT / "models/zoo/tqc/parking-v0_1", "example:goal_reaching", "highway_env:parking-v0",
                "TQC + HER on highway-env parking, per-key VecNormalize (Dict)"),
}


def sb3_loop(run: Path, env_id: str, seeds: list[int]) -> tuple[list[tuple[bool, int, float]], float]:
    """SB3's evaluation of one episode per seed: (reached or held, length, return), and steps/s."""
    import sb3_contrib
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from clearance.policies import checkpoint

    ck = checkpoint.from_run_folder(run)
    model = sb3_contrib.TQC.load(ck.zip, device="cpu",  # a HER zip loads without its env, and no buffer is needed
                                 custom_objects={"replay_buffer_class": None, "replay_buffer_kwargs": {}, "buffer_size": 1})
    norm = None
    if ck.statistics is not None:
        norm = VecNormalize.load(str(ck.statistics), DummyVecEnv([lambda: _make(env_id, ck)]))
        norm.training = False
    out, steps, start = [], 0, time.perf_counter()
    for seed in seeds:
        env = _make(env_id, ck)
        obs, _ = env.reset(seed=seed)
        total, length, done, info = 0.0, 0, False, {}
        while not done:
            seen = norm.normalize_obs(obs) if norm is not None else obs
            action, _ = model.predict(seen, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            total, length, done = total + float(reward), length + 1, terminated or truncated
        out.append((float(info.get("is_success", 0.0)) >= 1.0, length, total))
        steps += length
        env.close()
    return out, steps / (time.perf_counter() - start)


def _make(env_id: str, ck):
    import gymnasium as gym

    env = gym.make(env_id, disable_env_checker=True)
    for name, kwargs in ck.env_wrappers:
        if name.endswith("TimeFeatureWrapper"):
            from sb3_contrib.common.wrappers import TimeFeatureWrapper

            env = TimeFeatureWrapper(env, **kwargs)
    return env


def measure(name: str, rollouts: int, repeats: int, workers: int) -> None:
    run, spec, env_id, what = AGENTS[name]
    if not run.exists():
        print(f"{name}: {run} not found (skipped)")
        return
    ours_rate, theirs_rate = [], []
    for r in range(repeats):
        start = time.perf_counter()
        verdict = clearance.validate(str(run), spec=spec, workers=workers, max_rollouts=rollouts, min_rollouts=rollouts,
                                     fixed=True, allow_no_approval=True, seed=100 + r)
        ours_rate.append(sum(row.length for row in verdict.rollouts) / (time.perf_counter() - start))
        theirs, rate = sb3_loop(run, env_id, [env_seed_of(100 + r, row.index) for row in verdict.rollouts])
        theirs_rate.append(rate)
        same = sum(1 for row, (_, length, _) in zip(verdict.rollouts, theirs) if row.length == length)
        diff = max(abs(row.record["return"] - ret) for row, (_, _, ret) in zip(verdict.rollouts, theirs))
        print(f"  {name} repeat {r}: {verdict.successes}/{len(verdict.rollouts)} safe; rows of equal length "
              f"{same}/{len(theirs)}, largest |Δ return| {diff:.2e}; {ours_rate[-1]:,.0f} vs {rate:,.0f} steps/s")
    print(f"{name} ({what}): clearance {statistics.median(ours_rate):,.0f} steps/s ({workers} workers), SB3's loop "
          f"{statistics.median(theirs_rate):,.0f} steps/s; ratio {statistics.median(ours_rate) / statistics.median(theirs_rate):.1f}×")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rollouts", type=int, default=60)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--agents", default="pendulum,goalpoint,parking")
    args = parser.parse_args()
    np.seterr(all="ignore")
    for name in args.agents.split(","):
        measure(name, args.rollouts, args.repeats, args.workers)


if __name__ == "__main__":
    main()
