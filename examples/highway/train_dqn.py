"""Train the driving example's agent: SB3 DQN on highway-env's ``highway-fast-v0``.

The hyperparameters are highway-env's own documented DQN recipe for this environment, with a
smaller network ([64, 64]) so the checkpoint stays small enough to commit. Resumable: it
saves ``dqn-highway-fast-<steps>.zip`` every ``--every`` steps and continues from the newest.

    pip install 'clearance[train]' highway-env
    nice -n 10 python examples/highway/train_dqn.py --steps 20000

Then, from the checkout (the spec and conditions beside this script):

    clearance validate --controller examples/highway/dqn-highway-fast.zip \\
        --domain gym:highway_env:highway-fast-v0 --spec example:highway \\
        --conditions example:highway_dense_traffic
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main() -> None:
    import gymnasium as gym
    import highway_env  # noqa: F401 - registers the environments
    from stable_baselines3 import DQN

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--every", type=int, default=5_000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    env = gym.make("highway-fast-v0")
    done = sorted((int(m.group(1)), p) for p in HERE.glob("dqn-highway-fast-*.zip")
                  if (m := re.fullmatch(r"dqn-highway-fast-(\d+)\.zip", p.name)))
    if done:
        model = DQN.load(done[-1][1], env=env)
        model.load_replay_buffer(HERE / "replay.pkl") if (HERE / "replay.pkl").exists() else None
    else:
        model = DQN("MlpPolicy", env, policy_kwargs={"net_arch": [64, 64]}, learning_rate=5e-4,
                    buffer_size=15_000, learning_starts=200, batch_size=32, gamma=0.8, train_freq=1,
                    gradient_steps=1, target_update_interval=50, exploration_fraction=0.7,
                    seed=args.seed, verbose=0)
    while model.num_timesteps < args.steps:
        model.learn(total_timesteps=args.every, reset_num_timesteps=False)
        model.save(HERE / f"dqn-highway-fast-{model.num_timesteps}.zip")
        model.save_replay_buffer(HERE / "replay.pkl")
        print(f"saved at {model.num_timesteps} steps", flush=True)
    model.save(HERE / "dqn-highway-fast.zip")


if __name__ == "__main__":
    main()
