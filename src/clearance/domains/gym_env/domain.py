"""A registered Gymnasium environment as a domain: its spaces, quantities and parameters read
from one environment built and stepped once (the module docstring of ``gym_env`` says what a
user may set and judge)."""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from clearance.conditions import ConditionDistribution, Fixed, ParameterRange
from clearance.domains.base import ActionSpace, EndReason, resolve_with_base
from clearance.domains.gym_env.appliers import APPLIERS, MAKE
from clearance.domains.gym_env.episode import NUMBERS, TERMINATED, TRUNCATED, GymSimulator
from clearance.domains.gym_env.make import make_env
from clearance.domains.gym_env.perturbations import GENERIC, IMAGE, NOMINAL
from clearance.domains.nuisance import NuisanceComponent
from clearance.domains.observations import Layout, observation_quantities, observation_ranges
from clearance.domains.random_action import RandomAction
from clearance.errors import ConfigError, expected
from clearance.safety import SafetySpec

PREFIX = "gym:"
END_REASONS = {
    TERMINATED: EndReason("the environment ended the episode (its `terminated`: a goal, a fall, a crash — "
                          "`last_reward` and `info.*` tell which)"),
    TRUNCATED: EndReason("its time limit ended the episode (`truncated`)", truncated=True),
}


def _observation_boxes(space: Any, env_id: str) -> tuple[Layout | None, list[Any]]:
    """The Box (or, of a Dict observation, the Boxes in its key order, with its layout)."""
    kind = type(space).__name__
    if kind == "Box":
        return None, [space]
    if kind != "Dict":
        raise ConfigError(expected("a Box or Dict observation space (Discrete observations are not read yet)",
                                   f"{kind} in {env_id}"))
    layout, boxes = [], []
    for key, sub in space.spaces.items():
        if type(sub).__name__ != "Box":
            raise ConfigError(expected(f"a Box under every key of {env_id}'s Dict observations",
                                       f"{type(sub).__name__} under {key!r}"))
        layout.append((str(key), int(np.prod(sub.shape))))
        boxes.append(sub)
    if not boxes:
        raise ConfigError(expected(f"at least one key in {env_id}'s Dict observations", "an empty Dict"))
    return tuple(layout), boxes


class GymDomain:
    """A registered Gymnasium environment as a domain (see ``gym_env``'s docstring)."""

    end_reasons = END_REASONS
    #: What a gym: domain can say of its nuisance: the environment draws from its own generator
    #: (roles unknown to clearance, so nothing is movable), and the perturbations' noise.
    nuisance_components = (
        NuisanceComponent("env_draws", "whatever the environment draws from np_random, in its own order "
                          "(reset(seed=env_seed))", "reset and step", "env_seed"),
        NuisanceComponent("obs_noise", "N(0, obs_noise) per observation component (obs_noise.KEY per key)",
                          "observation", "noise_rng"),
        NuisanceComponent("image_noise", "N(0, image_noise) per pixel (camera frames)", "observation", "noise_rng"),
    )
    #: Before the domain spoke Gymnasium's words it recorded a termination as a rest and a
    #: truncation as a timeout.
    renamed_end_reasons = {"rest": TERMINATED, "timeout": TRUNCATED}

    def __init__(self, env_id: str) -> None:
        self.env_id = env_id
        self.name = PREFIX + env_id
        env = make_env(env_id)
        try:
            obs_space, act_space = env.observation_space, env.action_space
            kind = type(act_space).__name__
            self.observation_layout, boxes = _observation_boxes(obs_space, env_id)
            self.observation_dim = sum(int(np.prod(b.shape)) for b in boxes)
            #: The observation's shape (a Box's; None for a Dict): how a pixel policy lays out its rows.
            self.observation_shape = tuple(int(v) for v in boxes[0].shape) if self.observation_layout is None else None
            #: Images (SB3's test: a 3-D uint8 Box) have no per-pixel quantities, and a camera's perturbations.
            self.image = self.observation_shape is not None and len(self.observation_shape) == 3 and \
                np.dtype(boxes[0].dtype) == np.uint8
            self._obs_low = np.concatenate([np.broadcast_to(b.low, b.shape).ravel() for b in boxes]).astype(np.float64).tolist()
            self._obs_high = np.concatenate([np.broadcast_to(b.high, b.shape).ravel() for b in boxes]).astype(np.float64).tolist()
            #: What a time-feature wrapper of RL Zoo counts to (the registered time limit) and rounds to.
            self.max_episode_steps = getattr(env.spec, "max_episode_steps", None)
            main = boxes[[k for k, _ in self.observation_layout].index("observation")] \
                if self.observation_layout and "observation" in dict(self.observation_layout) else boxes[0]
            self.observation_dtype = np.dtype(main.dtype).name
            if kind == "Discrete":
                self.action_space = ActionSpace("discrete", n=int(act_space.n))
                self._low = self._high = np.zeros(1)
            elif kind == "Box":
                self.action_space = ActionSpace("box", dim=int(np.prod(act_space.shape)))
                self._low = np.broadcast_to(act_space.low, act_space.shape).ravel().astype(np.float64)
                self._high = np.broadcast_to(act_space.high, act_space.shape).ravel().astype(np.float64)
            else:
                raise ConfigError(expected("a Box or Discrete action space", f"{kind} in {env_id}"))
            self.action_dim = self.action_space.width
            #: Per applier (appliers.py): NAME → default of what its conditions may set.
            self._found = [{} if a.after_first_reset else a.discover(env) for a in APPLIERS]
            env.reset(seed=0)
            self._found = [a.discover(env) if a.after_first_reset else found for a, found in zip(APPLIERS, self._found)]
            _, _, _, _, info = env.step(env.action_space.sample())
            self.info_keys = tuple(sorted(k for k, v in (info or {}).items()
                                          if isinstance(k, str) and isinstance(v, NUMBERS)))
        finally:
            env.close()
        obs = [] if self.image else observation_quantities(self.observation_dim, self.observation_layout)
        info_q = [f"info.{k}.{s}" for k in self.info_keys for s in ("sum", "max", "final")]
        self.outcome_quantities = ("return", "length", "terminated", "truncated", "last_reward", *obs, *info_q)

    def quantity_ranges(self) -> dict[str, tuple[float, float]]:
        """The values each outcome quantity can take: the observation quantities within the
        observation space's bounds (the record holds the true observations, before sensor
        noise), the flags 0 or 1. ``length`` and ``return`` are left out: a ``make.*``
        keyword can move the time limit, and Gymnasium declares no reward bounds."""
        ranges = {} if self.image else observation_ranges(self._obs_low, self._obs_high, self.observation_layout)
        ranges.update(terminated=(0.0, 1.0), truncated=(0.0, 1.0))
        return ranges

    def zero_action(self) -> Any:
        return 0 if self.action_space.kind == "discrete" else np.zeros(self.action_space.dim, dtype=np.float32)

    def presets(self) -> Mapping[str, ConditionDistribution]:
        return {"nominal": ConditionDistribution("nominal", dict(NOMINAL))}

    def parameter_ranges(self) -> Mapping[str, ParameterRange]:
        noise = {f"obs_noise.{k}": ParameterRange(0.0, 10.0, description=f"std of Gaussian noise on {k!r}'s components")
                 for k, _ in self.observation_layout or ()}
        ranges: dict[str, ParameterRange] = {**GENERIC, **(IMAGE if self.image else {}), **noise}
        for applier, found in zip(APPLIERS, self._found):
            ranges.update(applier.ranges(found))
        return ranges

    def noise_scale(self, conditions: Mapping[str, Any]) -> Any:
        """The sensor noise's std: ``obs_noise`` (a number), or per component where a Dict
        observation's ``obs_noise.KEY`` sets a key's own."""
        noise = float(conditions.get("obs_noise", 0.0))
        if not self.observation_layout or not any(k.startswith("obs_noise.") for k in conditions):
            return noise
        return np.concatenate([np.full(size, float(conditions.get(f"obs_noise.{key}", noise)))
                               for key, size in self.observation_layout])

    def resolve_conditions(self, dist: ConditionDistribution) -> ConditionDistribution:
        made: dict[str, Any] = {k: m for k, m in dist.marginals.items() if k.startswith(MAKE)}
        for k, m in made.items():
            if not isinstance(m, Fixed):
                raise ConfigError(expected(f"{k} as a fixed value (a make keyword builds one environment per value)",
                                           m.describe()))
        if made:
            make_env(self.env_id, **{k[len(MAKE):]: m.value for k, m in made.items()}).close()  # refused here, not mid-campaign
        if self.action_space.kind == "discrete":
            for k in ("action_gain", "action_bias"):
                if k in dist.marginals and dist.marginals[k] != NOMINAL[k]:
                    raise ConfigError(expected(f"no {k} for {self.name}'s Discrete({self.action_space.n}) actions",
                                               dist.marginals[k].describe()))
        rest = ConditionDistribution(dist.name, {k: m for k, m in dist.marginals.items() if k not in made}, dist.base)
        resolved = resolve_with_base(rest, self.presets(), self.parameter_ranges())
        return ConditionDistribution(resolved.name, {**resolved.marginals, **made})

    def default_spec(self) -> SafetySpec:
        raise ConfigError(expected(
            f"--spec FILE for {self.name} (clearance knows nothing of what is safe in it), e.g. "
            '[[constraint]] name = "upright" quantity = "obs.2.max_abs" abs_max = 0.2 — '
            f"`clearance domains {self.name}` lists the quantities", "no --spec"))

    def make_simulator(self, render_mode: str | None = None) -> GymSimulator:
        return GymSimulator(self, render_mode)

    def builtin_controllers(self) -> Mapping[str, Callable[[], Any]]:
        # A partial of RandomAction: its declared identity holds the space and the bounds
        # (policies/builtin_identity.py), the same in every process.
        return {"random": functools.partial(RandomAction, self.action_space, self._low, self._high)}


def gym_domain(domain_name: str) -> GymDomain:
    """The domain ``gym:ENV_ID`` names."""
    return GymDomain(domain_name[len(PREFIX):])
