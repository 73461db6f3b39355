"""A complete user domain: swing Gymnasium's Pendulum-v1 up and hold it there.

Run it without changing clearance:

    clearance validate --domain examples.pendulum_domain:make_domain \\
        --controller examples.pendulum_domain:EnergyPD --conditions windy

A rollout is safe when the pendulum is upright (|θ| ≤ 0.2 rad) and nearly still
(|θ̇| ≤ 1 rad/s) over the last 50 of its 200 steps. Operating conditions vary the mass,
length and torque limit and add a random torque disturbance.

Actions are torques in N·m, as Gymnasium's Pendulum takes them (its ``Box(-2, 2)``), and the
environment saturates them at the condition's torque limit, as Gymnasium does: an RL Zoo
SAC agent's actions pass through unchanged. (An earlier version clipped actions to [−1, 1]
and multiplied by the limit: it doubled such an agent's gain and approved it.)
"""

from __future__ import annotations

import numpy as np

from clearance.conditions import ConditionDistribution, Fixed, ParameterRange, Uniform
from clearance.domains import ActionSpace, EndReason, EpisodeOutcome, resolve_with_base
from clearance.safety import Constraint, SafetySpec

STEPS = 200
HOLD = 50  # the last HOLD steps must be upright and still


class PendulumSimulator:
    """One environment slot: start(ζ, seed, noise_rng) -> obs; step(action) -> (obs, done); outcome()."""

    def __init__(self, render_mode=None):
        from gymnasium.envs.classic_control.pendulum import PendulumEnv

        self.env = PendulumEnv(render_mode=render_mode)

    def start(self, conditions, env_seed, noise_rng):
        self.env.m = float(conditions["mass"])
        self.env.l = float(conditions["length"])
        self.env.max_torque = float(conditions["max_torque"])
        self.disturbance = float(conditions["disturbance"])
        self.rng = noise_rng
        obs, _ = self.env.reset(seed=int(env_seed))
        self.steps, self.reward, self.end_reason = 0, 0.0, None
        self.worst_theta, self.worst_omega = 0.0, 0.0
        return obs

    def step(self, action):
        # The controller's torque as Gymnasium takes it; PendulumEnv.step clips it to max_torque.
        torque = float(action[0]) + self.rng.normal(0.0, self.disturbance)
        obs, reward, _, _, _ = self.env.step(np.array([torque], dtype=np.float32))
        self.steps += 1
        self.reward += float(reward)
        theta, omega = self.env.state  # the true state, not the observation
        theta = (theta + np.pi) % (2 * np.pi) - np.pi
        if self.steps > STEPS - HOLD:
            self.worst_theta = max(self.worst_theta, abs(float(theta)))
            self.worst_omega = max(self.worst_omega, abs(float(omega)))
        if self.steps >= STEPS:
            self.end_reason = "timeout"
        return obs, self.end_reason is not None

    def render(self):  # optional: lets `clearance replay` draw an animation
        return self.env.render()

    def outcome(self):
        return EpisodeOutcome(record={"hold_theta": self.worst_theta, "hold_omega": self.worst_omega},
                              reward=self.reward, length=self.steps, end_reason=self.end_reason)


class EnergyPD:
    """Pump energy until near the top, then a PD law holds it: memoryless, batched; torques in
    N·m up to Gymnasium's nominal 2 (the environment saturates them at the condition's limit)."""

    observation_dim = 3
    action_dim = 1

    def act(self, observations, generators=None):
        cos, sin, omega = (np.asarray(observations, dtype=float)[:, i] for i in range(3))
        theta = np.arctan2(sin, cos)
        near_top = cos > 0.85
        pd = -(9.0 * theta + 1.8 * omega)
        energy = omega**2 / 2 + 10.0 * (cos - 1.0)  # 0 at the top, for unit mass and length
        pump = -np.sign(omega * energy + 1e-9) * 1.0
        return 2.0 * np.clip(np.where(near_top, pd, pump), -1, 1)[:, None]


class PendulumDomain:
    name = "pendulum"
    observation_dim = 3
    action_dim = 1
    action_space = ActionSpace("box", dim=1)  # torques, Gymnasium's Box(-2, 2): passed through
    outcome_quantities = ("hold_theta", "hold_omega")
    #: Every end reason the simulator gives (the protocol adds ``error``): judged by the hold, never by a fall.
    end_reasons = {"timeout": EndReason("the 200-step episode ran to its end", truncated=True)}

    def presets(self):
        base = {"mass": Fixed(1.0), "length": Fixed(1.0), "max_torque": Fixed(2.0), "disturbance": Fixed(0.0)}
        windy = {"mass": Uniform(0.8, 1.3), "length": Uniform(0.8, 1.2), "max_torque": Uniform(1.6, 2.0),
                 "disturbance": Uniform(0.0, 0.25)}
        return {"nominal": ConditionDistribution("nominal", base), "windy": ConditionDistribution("windy", windy)}

    def parameter_ranges(self):
        return {"mass": ParameterRange(0.1, 5.0), "length": ParameterRange(0.1, 3.0),
                "max_torque": ParameterRange(0.1, 10.0), "disturbance": ParameterRange(0.0, 2.0)}

    def resolve_conditions(self, dist):
        # A conditions file may say `base = "windy"`; missing parameters come from that preset.
        return resolve_with_base(dist, self.presets(), self.parameter_ranges())

    def default_spec(self):
        return SafetySpec("upright", (Constraint("upright", "hold_theta", "max", 0.2),
                                      Constraint("still", "hold_omega", "max", 1.0)))

    def make_simulator(self, render_mode=None):
        return PendulumSimulator(render_mode)

    def builtin_controllers(self):
        return {"energy-pd": EnergyPD}


def make_domain():
    """The factory clearance calls for ``--domain examples.pendulum_domain:make_domain``."""
    return PendulumDomain()
