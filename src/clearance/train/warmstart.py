"""Warm start by behaviour cloning with DAgger (``clearance train --warm-start CONTROLLER``).

Reward shaping alone plateaus below the requirement here (the safe zoo's PPO from scratch:
~70–80 % safe under ``paper``, with pitch and horizontal speed at touchdown binding). A
practitioner's next step is to start RL from a demonstrator instead of from noise
(kickstarting, DQfD, residual/BC-initialised policies): here, the domain's own built-in
controller (the tuned heuristic sits near p0).

1. Round 0 rolls the demonstrator out on the training distribution and records
   (observation seen, demonstrator action).
2. Each DAgger round (Ross, Gordon & Bagnell 2011) rolls the *current* policy out, labels
   the states it visits with the demonstrator's action, and refits on everything so far:
   the clone learns to recover from its own mistakes, not only the demonstrator's states.
3. The policy's mean network is fitted by mean squared error (Adam), and its action noise
   is set small, so PPO fine-tunes the clone instead of drowning it in exploration.

Every episode draws ζ and seeds from the training stream of the seed tree
(``TestbedEnv`` with ranks past the vectorised environments'), never a validation seed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

#: TestbedEnv ranks used for warm-start data: beyond any n_envs of the run itself.
DATA_RANK = 10_000


@dataclass(frozen=True)
class WarmStart:
    demonstrator: str
    episodes: int = 200
    dagger_rounds: int = 3
    dagger_episodes: int = 100
    epochs: int = 30
    batch_size: int = 512
    learning_rate: float = 1e-3
    action_std: float = 0.15
    #: RL steps during which only the critic learns: an untrained value function's advantages
    #: would otherwise tear the clone apart in PPO's first updates.
    critic_warmup_steps: int = 300_000

    def describe(self) -> dict[str, Any]:
        return asdict(self)


def _collect(env: Any, act: Callable[[np.ndarray], np.ndarray], label: Callable[[np.ndarray], np.ndarray],
             episodes: int) -> tuple[list[np.ndarray], list[np.ndarray], float]:
    """Observations visited by ``act`` and the demonstrator's labels for them; safe rate."""
    xs, ys, safe = [], [], 0
    for _ in range(episodes):
        obs, _ = env.reset()
        done = False
        info: dict[str, Any] = {}
        while not done:
            x = np.asarray(obs, dtype=np.float32)[None, :]
            xs.append(x[0])
            ys.append(label(x)[0])
            obs, _, terminated, truncated, info = env.step(act(x)[0])
            done = terminated or truncated
        safe += bool(info.get("safe", False))
    return xs, ys, safe / max(episodes, 1)


def behaviour_clone(model: Any, make_env: Callable[[int], Any], demonstrator: Any, ws: WarmStart,
                    log: Callable[[str], None] = print) -> dict[str, Any]:
    """Fit ``model``'s policy (an SB3 PPO/A2C with a Gaussian head) to ``demonstrator``."""
    import torch

    env = make_env(DATA_RANK)
    policy = model.policy

    def demo(x: np.ndarray) -> np.ndarray:
        return np.clip(np.asarray(demonstrator.act(x.astype(np.float64)), dtype=np.float32), -1.0, 1.0)

    def clone(x: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            action, _ = model.predict(x, deterministic=True)
        return np.asarray(action, dtype=np.float32)

    xs, ys, demo_safe = _collect(env, demo, demo, ws.episodes)
    history = [{"round": 0, "policy": "demonstrator", "safe_rate": demo_safe, "samples": len(xs)}]
    log(f"warm start: demonstrator {ws.demonstrator} safe {demo_safe:.2f} on {ws.episodes} episodes, {len(xs)} samples")
    loss = _fit(policy, np.array(xs), np.array(ys), ws)
    for r in range(1, ws.dagger_rounds + 1):
        more_x, more_y, clone_safe = _collect(env, clone, demo, ws.dagger_episodes)
        history.append({"round": r, "policy": "clone", "safe_rate": clone_safe, "samples": len(more_x),
                        "fit_loss": loss})
        log(f"warm start: DAgger round {r}: clone safe {clone_safe:.2f} ({len(more_x)} new samples, "
            f"fit loss {loss:.4f})")
        xs += more_x
        ys += more_y
        loss = _fit(policy, np.array(xs), np.array(ys), ws)
    with torch.no_grad():
        policy.log_std.fill_(math.log(ws.action_std))
    _, _, final_safe = _collect(env, clone, demo, ws.dagger_episodes)
    history.append({"round": ws.dagger_rounds + 1, "policy": "clone", "safe_rate": final_safe, "fit_loss": loss})
    log(f"warm start: clone safe {final_safe:.2f} after {ws.dagger_rounds} DAgger rounds (fit loss {loss:.4f})")
    env.close()
    return {**ws.describe(), "rounds": history}


def _fit(policy: Any, x: np.ndarray, y: np.ndarray, ws: WarmStart) -> float:
    """MSE of the policy's mean action against the labels; returns the last epoch's loss."""
    import torch

    params = [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]
    if hasattr(policy, "features_extractor"):
        params += list(policy.features_extractor.parameters())
    opt = torch.optim.Adam(params, lr=ws.learning_rate)
    xt, yt = torch.as_tensor(x, dtype=torch.float32), torch.as_tensor(y, dtype=torch.float32)
    gen = torch.Generator().manual_seed(len(x))  # deterministic given the data
    last = math.nan
    for _ in range(ws.epochs):
        perm = torch.randperm(len(xt), generator=gen)
        total = 0.0
        for i in range(0, len(xt), ws.batch_size):
            idx = perm[i:i + ws.batch_size]
            features = policy.extract_features(xt[idx])
            latent = policy.mlp_extractor.forward_actor(features)
            mean = policy.action_net(latent)
            loss = torch.mean((mean - yt[idx]) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        last = total / len(xt)
    return last


def set_actor_trainable(policy: Any, trainable: bool) -> None:
    """Freeze or release the actor (mean network and log-std); the critic always trains."""
    params = [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters(), policy.log_std]
    for p in params:
        p.requires_grad_(trainable)
