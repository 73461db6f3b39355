"""The balancing domain: Gymnasium CartPole-v1 under randomized physics.

A different kind of safety event from the landing domain: not a state at one moment
(touchdown) but an invariant over the whole episode. A rollout is safe when, for all
500 steps, the pole stays within a tighter angle than Gymnasium's 12° termination and
the cart stays near the centre of the track.

Operating conditions ζ: pole half-length, pole and cart masses, push force, gravity,
process noise on the pole's angular velocity (gusts), sensor noise and the spread of the
initial state. The built-in ``pd`` controller (a bang-bang PD law on angle and position)
balances the nominal pole every time and fails on some long, heavy, gusty ones.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from clearance.conditions import ConditionDistribution, Fixed, ParameterRange, Uniform
from clearance.conditions.distribution import Marginal
from clearance.domains.base import ActionSpace, EndReason, EpisodeOutcome, PresetDomain
from clearance.domains.observations import observation_quantities, observation_ranges, observation_statistics
from clearance.safety import Constraint, SafetySpec

MAX_STEPS = 500
#: Its own quantities, then the vocabulary of every domain built on a Gymnasium environment
#: (``domains/observations.py``): a spec written for ``gym:CartPole-v1`` judges the same here.
OUTCOME_QUANTITIES = ("survival", "max_abs_theta", "max_abs_x", "final_abs_x",
                      "return", "length", "terminated", "truncated", "last_reward", *observation_quantities(4))

RANGES = {
    "length": ParameterRange(0.1, 2.0, description="pole half-length (m)"),
    "masspole": ParameterRange(0.01, 1.0, description="pole mass (kg)"),
    "masscart": ParameterRange(0.1, 5.0, description="cart mass (kg)"),
    "force_mag": ParameterRange(1.0, 30.0, description="push force (N)"),
    "gravity": ParameterRange(1.0, 20.0, description="gravity (m/s²)"),
    "gust": ParameterRange(0.0, 1.0, description="std of the pole's angular-velocity noise per step (rad/s)"),
    "sensor_noise": ParameterRange(0.0, 0.5, description="std of Gaussian noise on every observation"),
    "initial_spread": ParameterRange(0.0, 0.2, description="initial state ~ U(±spread) per component"),
}
NOMINAL: dict[str, Marginal] = {"length": Fixed(0.5), "masspole": Fixed(0.1), "masscart": Fixed(1.0), "force_mag": Fixed(10.0),
           "gravity": Fixed(9.8), "gust": Fixed(0.0), "sensor_noise": Fixed(0.0), "initial_spread": Fixed(0.05)}
RANDOMIZED: dict[str, Marginal] = {"length": Uniform(0.3, 1.2), "masspole": Uniform(0.05, 0.4), "masscart": Uniform(0.6, 1.6),
              "force_mag": Uniform(6.0, 14.0), "gravity": Uniform(9.0, 10.6), "gust": Uniform(0.0, 0.06),
              "sensor_noise": Fixed(0.01), "initial_spread": Fixed(0.08)}
STRESS: dict[str, Marginal] = {**RANDOMIZED, "length": Uniform(0.3, 1.6), "gust": Uniform(0.0, 0.15), "force_mag": Uniform(5.0, 12.0),
          "sensor_noise": Fixed(0.03), "initial_spread": Fixed(0.1)}
PRESETS = {"nominal": ConditionDistribution("nominal", NOMINAL),
           "randomized": ConditionDistribution("randomized", RANDOMIZED),
           "stress": ConditionDistribution("stress", STRESS)}
SPEC = SafetySpec("balance", (
    Constraint("survives", "survival", "min", 1.0),
    Constraint("pole_upright", "max_abs_theta", "max", 0.15),
    Constraint("stays_centred", "max_abs_x", "max", 1.5),
))


class CartPoleSimulator:
    def __init__(self, render_mode: str | None = None) -> None:
        from gymnasium.envs.classic_control.cartpole import CartPoleEnv

        self.env = CartPoleEnv(render_mode=render_mode)

    def start(self, conditions: Mapping[str, Any], env_seed: int, noise_rng: np.random.Generator) -> np.ndarray:
        env = self.env
        for k in ("length", "masspole", "masscart", "force_mag", "gravity"):
            setattr(env, k, float(conditions[k]))
        # CartPoleEnv derives these in __init__ only; recompute them for the new masses.
        env.total_mass = env.masspole + env.masscart
        env.polemass_length = env.masspole * env.length
        env.reset(seed=int(env_seed))
        spread = float(conditions["initial_spread"])
        env.state = env.np_random.uniform(-spread, spread, size=4)
        self._gust = float(conditions["gust"])
        self._noise = float(conditions["sensor_noise"])
        self._rng = noise_rng
        self.steps, self.reward = 0, 0.0
        self.end_reason: str | None = None
        self._max_theta = abs(float(env.state[2]))
        self._max_x = abs(float(env.state[0]))
        self._seen = [np.asarray(env.state, dtype=np.float32)]
        self.terminated, self.last_reward = False, 0.0
        return self._observe()

    def _observe(self) -> np.ndarray:
        obs = np.asarray(self.env.state, dtype=np.float32)
        if self._noise > 0:
            obs = obs + self._rng.normal(0.0, self._noise, size=4).astype(np.float32)
        return obs

    def step(self, action: np.ndarray) -> tuple[np.ndarray, bool]:
        env = self.env
        _, reward, terminated, _, _ = env.step(int(action[0]))  # Gymnasium's Discrete(2): 0 left, 1 right
        if self._gust > 0:
            state = np.array(env.state, dtype=np.float64)
            state[3] += self._rng.normal(0.0, self._gust)
            env.state = state
        self.steps += 1
        self.reward += float(reward)
        self.last_reward, self.terminated = float(reward), bool(terminated)
        self._seen.append(np.asarray(env.state, dtype=np.float32))
        x, _, theta, _ = (float(v) for v in np.asarray(env.state))
        self._max_theta = max(self._max_theta, abs(theta))
        self._max_x = max(self._max_x, abs(x))
        if terminated:
            self.end_reason = "out_of_bounds" if abs(x) > env.x_threshold else "pole_fell"
        elif self.steps >= MAX_STEPS:
            self.end_reason = "timeout"
        return self._observe(), self.end_reason is not None

    def outcome(self) -> EpisodeOutcome:
        record: dict[str, float | None] = {
            "survival": self.steps / MAX_STEPS if self.end_reason == "timeout" else (self.steps - 1) / MAX_STEPS,
            "max_abs_theta": self._max_theta, "max_abs_x": self._max_x,
            "final_abs_x": abs(float(np.asarray(self.env.state)[0])),
            # As gym:CartPole-v1 records them: its time limit is these 500 steps.
            "return": self.reward, "length": float(self.steps), "terminated": float(self.terminated),
            "truncated": float(self.end_reason == "timeout"), "last_reward": self.last_reward,
            **observation_statistics(self._seen)}
        return EpisodeOutcome(record=record, reward=self.reward, length=self.steps, end_reason=self.end_reason or "error")

    def render(self) -> Any:
        return self.env.render()

    def close(self) -> None:
        self.env.close()


class PDController:
    """Bang-bang PD law: push towards where the pole is falling, and back towards the centre
    (Gymnasium's actions: 1 pushes right, 0 left)."""

    name = "pd"
    observation_dim = 4
    action_dim = 1
    action_space = ActionSpace("discrete", n=2)
    #: The declared identity (``policies/builtin_identity.py``): raise the version if the law changes.
    LAW, LAW_VERSION = "cart-pole/pd", 1
    GAINS = {"k_theta": 10.0, "k_omega": 1.5, "k_x": 0.3, "k_v": 0.6}

    def __init__(self) -> None:
        g = self.GAINS
        self.k = (g["k_x"], g["k_v"], g["k_theta"], g["k_omega"])

    def act(self, observations: np.ndarray, generators: Sequence[np.random.Generator] | None = None) -> np.ndarray:
        s = np.asarray(observations, dtype=np.float64)
        k_x, k_v, k_t, k_w = self.k
        return (k_t * s[:, 2] + k_w * s[:, 3] + k_x * s[:, 0] + k_v * s[:, 1] > 0).astype(np.float64)[:, None]


class RandomPushController:
    """A push to a random side each step, from the rollout's own generator: the sign of a
    uniform draw, not ``RandomAction``'s choice of an integer — another draw, and the rows of
    ledgers recorded with it must re-simulate."""

    name = "random"
    LAW, LAW_VERSION = "cart-pole/random-push", 1
    observation_dim = 4
    action_dim = 1
    action_space = ActionSpace("discrete", n=2)

    def act(self, observations: np.ndarray, generators: Sequence[np.random.Generator] | None = None
            ) -> np.ndarray:
        if generators is None:
            raise ValueError("the random controller needs one generator per observation row")
        return np.array([[float(g.uniform(-1, 1) > 0)] for g in generators]) if len(observations) else np.zeros((0, 1))


class CartPoleDomain(PresetDomain):
    name = "cart-pole"
    default_conditions = "randomized"
    env_id = "CartPole-v1"
    observation_dim = 4
    action_dim = 1
    action_space = ActionSpace("discrete", n=2)
    outcome_quantities = OUTCOME_QUANTITIES
    end_reasons = {
        "pole_fell": EndReason("the pole leaned past 12° (Gymnasium's termination)"),
        "out_of_bounds": EndReason("the cart left the track (|x| > 2.4)"),
        "timeout": EndReason(f"the {MAX_STEPS}-step limit: balanced to the end", truncated=True),
    }
    #: Before the domain declared its own words, a fallen pole was recorded as a crash.
    renamed_end_reasons = {"crash": "pole_fell"}
    PRESETS, RANGES, SPEC = PRESETS, RANGES, SPEC

    def make_simulator(self, render_mode: str | None = None) -> CartPoleSimulator:
        return CartPoleSimulator(render_mode)

    def builtin_controllers(self) -> Mapping[str, Callable[[], Any]]:
        return {"pd": PDController, "random": RandomPushController}

    def quantity_ranges(self) -> dict[str, tuple[float, float]]:
        """What ``spec check`` compares bounds with: the observation space's bounds (Gymnasium's
        CartPole: ±4.8 m, ±0.418 rad), the 0/1 flags and the 500-step horizon."""
        from typing import cast

        from gymnasium.envs.classic_control.cartpole import CartPoleEnv
        from gymnasium.spaces import Box

        space = cast(Box, CartPoleEnv().observation_space)
        ranges = observation_ranges(space.low.tolist(), space.high.tolist())
        ranges.update(terminated=(0.0, 1.0), truncated=(0.0, 1.0), length=(1.0, float(MAX_STEPS)),
                      survival=(0.0, 1.0))
        return ranges


__all__ = ["CartPoleDomain", "PDController"]
