"""``--domain gym:ENV_ID``: any registered Gymnasium environment, with no code.

**Nominal is Gymnasium's own episode**: rollout i is ``env.reset(seed=<its recorded env seed>)``
followed by the controller's actions, so a plain Gymnasium loop with the same policy and seed
gives the same return (``env.step`` is the same binary), and anyone can re-run a row.

**Episode quantities** a spec may name, for every environment: ``return``, ``length``,
``terminated``, ``truncated`` (1 or 0), ``last_reward`` (the final step's reward: what tells
a BipedalWalker's fall, −100, from its finish — both terminate); per observation component i
(the observation flattened): ``obs.i.max_abs``, ``obs.i.min``, ``obs.i.max``, ``obs.i.final`` of
the true observations, and ``obs.i.tail_min``, ``obs.i.tail_max``, ``obs.i.tail_max_abs`` over the
last quarter of the episode's steps (a state *held* at the end: Pendulum upright and still); per numeric ``info`` key the first step reports (Safety-Gymnasium's ``cost``,
highway-env's ``crashed``): ``info.KEY.sum``, ``info.KEY.max``, ``info.KEY.final``.

**Dict observations** (goal-conditioned environments: highway-env's ``parking-v0``,
Gymnasium-Robotics' Fetch tasks) are flattened key by key in the space's order, as SB3's
``MultiInputPolicy`` reads them; their components are named by key (``obs.desired_goal.0.final``,
``obs.achieved_goal.1.tail_max_abs``), and ``obs_noise.KEY`` sets the sensor noise of one key
(the others keep ``obs_noise``). Every key must be a ``Box``.

**Image observations** (a 3-D uint8 ``Box``: CarRacing, Atari) have no per-pixel quantities (a
spec judges the episode: ``return``, ``length``, ``info.*``), and two perturbations of what the
controller sees: ``image_noise`` (std, in pixel levels, of Gaussian noise) and
``image_brightness`` (a factor on every pixel), each result clipped to 0 … 255 and rounded to a
pixel level, as a camera delivers it.

**Operating conditions** (a conditions TOML, keys quoted where they hold a dot):

- ``"attr.NAME"``: an attribute of ``env.unwrapped`` set before each reset (CartPole's
  ``length``, ``masspole``, ``force_mag``), restored to its default before the next rollout,
  so a reused slot never accumulates changes; only numeric attributes the environment has;
- ``"config.NAME"``: a numeric entry of ``env.unwrapped.config`` (highway-env's convention:
  ``vehicles_density``, ``vehicles_count``, ``lanes_count``), set before the reset that reads
  it and restored to its default before the next rollout;
- ``"vehicles.NAME"``: a behaviour parameter of every vehicle the agent does not control
  (highway-env's ``road.vehicles``: the IDM's ``TIME_WANTED``, ``DISTANCE_WANTED``,
  ``COMFORT_ACC_MAX``, ``POLITENESS``, …), set on each of them after the reset that creates
  them (vehicles added later in the episode keep their class's values);
- ``"make.NAME"``: a keyword argument of ``gymnasium.make`` (LunarLander's ``gravity``,
  ``enable_wind``), one environment built per distinct value and kept in the slot;
- MuJoCo environments (``pip install 'clearance[mujoco]'``): ``mujoco.body_mass``,
  ``mujoco.geom_friction``, ``mujoco.actuator_gear``, ``mujoco.dof_damping``, ``mujoco.gravity``
  scale those ``MjModel`` arrays (a body's inertia with its mass) at each rollout's start, from
  the values the model was built with, so a reused slot never accumulates them;
- ``obs_noise`` (std of Gaussian noise added to what the controller sees, never to what is
  judged), ``action_gain`` and ``action_bias`` (a ``Box`` action becomes gain·a + bias),
  ``action_delay`` (the action taken k steps earlier is applied; the first k steps apply a zero
  action — 0 for ``Discrete``).

No default spec: what "safe" means is the user's to say (``--spec``); without one the domain
refuses with an example. End reasons: ``rest`` when the environment terminated the episode,
``timeout`` when its time limit truncated it.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from clearance.conditions import ConditionDistribution, Fixed, ParameterRange
from clearance.domains.base import ActionSpace, EpisodeOutcome, resolve_with_base
from clearance.domains.observations import (
    Layout,
    flatten_dict,
    observation_quantities,
    observation_ranges,
    observation_statistics,
)
from clearance.errors import ConfigError, DomainError, expected
from clearance.safety import SafetySpec

PREFIX = "gym:"
GENERIC = {
    "obs_noise": ParameterRange(0.0, 10.0, description="std of Gaussian noise on every observation component"),
    "action_gain": ParameterRange(0.0, 10.0, description="a Box action becomes gain·a + bias"),
    "action_bias": ParameterRange(-10.0, 10.0, description="added to every Box action component"),
    "action_delay": ParameterRange(0.0, 50.0, description="steps between an action and its effect (an integer)"),
}
#: Perturbations of image observations only (what a camera delivers: clipped, whole pixel levels).
IMAGE = {
    "image_noise": ParameterRange(0.0, 255.0, description="std of Gaussian noise on every pixel, in pixel levels"),
    "image_brightness": ParameterRange(0.0, 10.0, description="factor on every pixel (1: as rendered)"),
}
NOMINAL = {"obs_noise": Fixed(0.0), "action_gain": Fixed(1.0), "action_bias": Fixed(0.0), "action_delay": Fixed(0.0)}
#: MuJoCo domain randomization: a scale of each of these MjModel arrays (body masses with their
#: inertias, geom friction, actuator gear, joint damping, the gravity vector), applied at each
#: rollout's start to the values the model was built with.
MUJOCO = {
    "mujoco.body_mass": (("body_mass", "body_inertia"), "scale of every body's mass (and inertia)"),
    "mujoco.geom_friction": (("geom_friction",), "scale of every geom's friction coefficients"),
    "mujoco.actuator_gear": (("actuator_gear",), "scale of every actuator's gear (its strength)"),
    "mujoco.dof_damping": (("dof_damping",), "scale of every joint's damping"),
    "mujoco.gravity": (("opt.gravity",), "scale of the gravity vector"),
}


def _make(env_id: str, render_mode: str | None = None, **kwargs: Any) -> Any:
    import gymnasium as gym

    if render_mode is not None:  # not every environment takes the keyword
        kwargs = {**kwargs, "render_mode": render_mode}
    steps = kwargs.get("max_episode_steps")
    if isinstance(steps, float) and steps.is_integer():  # gym.make's own keyword wants an int; conditions hold floats
        kwargs["max_episode_steps"] = int(steps)
    try:
        # Without Gymnasium's passive checker: it only warns about a first reset and step the
        # domain checks itself, and then costs a wrapper's call on every step.
        return gym.make(env_id, disable_env_checker=True, **kwargs)
    except Exception as exc:  # noqa: BLE001 - an unknown id, a missing extra, a bad keyword
        raise ConfigError(expected(f"a Gymnasium environment gym.make({env_id!r}{', …' if kwargs else ''}) builds",
                                   f"{exc.__class__.__name__}: {str(exc)[:200]}")) from None


def _numeric_attributes(env: Any) -> dict[str, float]:
    """env.unwrapped's public numeric attributes (ints, floats, bools): what a condition may set."""
    return _numeric(vars(env.unwrapped))


def _numeric(values: Mapping[str, Any], upper: bool = False) -> dict[str, float]:
    return {k: float(v) for k, v in values.items() if isinstance(k, str) and not k.startswith("_")
            and (k.isupper() or not upper) and isinstance(v, (int, float, np.number)) and not isinstance(v, np.ndarray)}


def _config(env: Any) -> dict[str, Any]:
    """A copy of env.unwrapped.config (highway-env's settings, read at each reset), else {}."""
    config = getattr(env.unwrapped, "config", None)
    return dict(config) if isinstance(config, dict) else {}


def _other_vehicles(env: Any) -> list[Any]:
    """The vehicles on env.unwrapped.road that the agent does not control (highway-env), else []."""
    road = getattr(env.unwrapped, "road", None)
    ours = {id(v) for v in getattr(env.unwrapped, "controlled_vehicles", ())}
    return [v for v in getattr(road, "vehicles", ()) if id(v) not in ours]


def _vehicle_parameters(env: Any) -> dict[str, float]:
    """The numeric behaviour constants (upper-case class attributes) of the other vehicles' class."""
    others = _other_vehicles(env)
    if not others:
        return {}
    cls = type(others[0])
    return _numeric({k: getattr(cls, k) for k in dir(cls)}, upper=True)


def _typed(default: Any, value: Any) -> Any:
    """A condition's float in its default's type: a bool is value ≠ 0; where the default is an
    int, a whole value is an int (``lanes_count``) and any other stays a float (highway-env's
    ``vehicles_density`` defaults to the int 1 and means a real number)."""
    if isinstance(default, (bool, np.bool_)):
        return bool(value != 0)
    if isinstance(default, (int, np.integer)):
        return int(value) if float(value).is_integer() else float(value)
    return type(default)(value)


def _model_array(model: Any, path: str) -> Any:
    obj = model
    for part in path.split("."):
        obj = getattr(obj, part)
    return obj


def _model_arrays(env: Any) -> dict[str, np.ndarray]:
    """Copies of the MuJoCo model arrays a condition may scale, as built (empty for other envs)."""
    model = getattr(env.unwrapped, "model", None)
    if model is None or not hasattr(model, "body_mass"):
        return {}
    return {path: np.array(_model_array(model, path)) for paths, _ in MUJOCO.values() for path in paths}


def _scale_model(env: Any, defaults: dict[str, np.ndarray], conditions: Mapping[str, Any]) -> None:
    """Every array back to its built value (in place: MuJoCo reads the model's own memory), then
    scaled by this rollout's conditions."""
    if not defaults:
        return
    model = env.unwrapped.model
    for name, (paths, _) in MUJOCO.items():
        scale = float(conditions.get(name, 1.0))
        for path in paths:
            _model_array(model, path)[...] = defaults[path] * scale


def _same(obs: Any) -> Any:
    return obs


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


class GymSimulator:
    """One slot: an environment per distinct ``make.*`` value, ζ applied at each start."""

    def __init__(self, domain: GymDomain, render_mode: str | None = None) -> None:
        self.domain, self.render_mode = domain, render_mode
        #: Per ``make.*`` value: the env, its attributes, its config and its MuJoCo arrays as built
        #: (each env restored to its own defaults: a slot alternating two values mixes nothing).
        self._envs: dict[tuple, tuple[Any, dict[str, Any], dict[str, Any], Any]] = {}

    def start(self, conditions: Mapping[str, Any], env_seed: int, noise_rng: np.random.Generator) -> np.ndarray:
        kwargs = {k[5:]: v for k, v in sorted(conditions.items()) if k.startswith("make.")}
        key = tuple(sorted(kwargs.items()))
        if key not in self._envs:
            env = _make(self.domain.env_id, self.render_mode, **kwargs)
            self._envs[key] = (env, dict(vars(env.unwrapped)), _config(env), _model_arrays(env))
        self.env, defaults, config, model_defaults = self._envs[key]
        for name in self.domain.attributes:  # restore, then apply: a reused slot accumulates nothing
            setattr(self.env.unwrapped, name, defaults[name])
        if config:
            self.env.unwrapped.config.update(config)
        _scale_model(self.env, model_defaults, conditions)
        for k, v in conditions.items():
            if k.startswith("attr."):
                setattr(self.env.unwrapped, k[5:], _typed(defaults[k[5:]], v))
            elif k.startswith("config."):
                self.env.unwrapped.config[k[7:]] = _typed(config[k[7:]], v)
        self._noise = self.domain.noise_scale(conditions)
        self._noisy = bool(np.any(np.asarray(self._noise) > 0))  # once a rollout, not every step
        self._image = (float(conditions.get("image_noise", 0.0)), float(conditions.get("image_brightness", 1.0))) \
            if self.domain.image else None
        self._camera_on = self._image is not None and self._image != (0.0, 1.0)
        self._gain, self._bias = float(conditions.get("action_gain", 1.0)), float(conditions.get("action_bias", 0.0))
        self._pending = [self.domain.zero_action()] * int(round(float(conditions.get("action_delay", 0.0))))
        self._rng = noise_rng
        obs, info = self.env.reset(seed=int(env_seed))
        _check_observation(self.domain.env_id, obs, "reset()")
        layout = self.domain.observation_layout
        self._flat = _same if layout is None else functools.partial(flatten_dict, layout=layout)
        behaviour = {k[9:]: float(v) for k, v in conditions.items() if k.startswith("vehicles.")}
        for vehicle in _other_vehicles(self.env) if behaviour else ():
            for name, value in behaviour.items():  # an instance attribute: the class keeps its own
                setattr(vehicle, name, _typed(getattr(vehicle, name), value))
        self.steps, self.reward, self.last_reward = 0, 0.0, 0.0
        self.end_reason: str | None = None
        self.terminated = self.truncated = False
        # The true observations, kept as they come; their statistics are taken once, at the end
        # (a step then costs a list append: CartPole's step itself is ~10 µs).
        self._keep = not self.domain.image  # an image's frames are not kept: it has no per-pixel quantities
        self._seen: list[Any] = [self._flat(obs)] if self._keep else []
        self._infos: list[Any] = []  # each step's info, read once at the end (Hopper reports 8 keys a step)
        box = self.env.action_space  # through three wrappers' properties: looked up once, not every step
        self._box = (box.shape, box.dtype) if self.domain.action_space.kind == "box" else None
        return self._observe(obs)

    def _observe(self, obs: Any) -> np.ndarray:
        if self._camera_on:
            return self._camera(obs)
        seen = np.asarray(self._flat(obs), dtype=np.float32).reshape(-1)
        if self._noisy:  # a scalar std, or one per component (obs_noise.KEY)
            seen = seen + self._rng.normal(0.0, self._noise, size=seen.shape).astype(np.float32)
        return seen

    def _camera(self, obs: Any) -> np.ndarray:
        """An image as a perturbed camera delivers it: brightness, noise, clipped, whole levels."""
        noise, brightness = self._image or (0.0, 1.0)
        pixels = np.asarray(obs, dtype=np.float64).reshape(-1) * brightness
        if noise > 0:
            pixels += self._rng.normal(0.0, noise, size=pixels.shape)
        return np.rint(np.clip(pixels, 0.0, 255.0)).astype(np.float32)

    def _apply(self, action: np.ndarray) -> Any:
        if self._box is None:
            return int(action[0])
        shape, dtype = self._box
        if self._gain == 1.0 and self._bias == 0.0:  # gain·a + bias in one call: a, its −0.0 made +0.0
            return np.add(action, dtype.type(0.0), dtype=dtype).reshape(shape)
        return (np.asarray(action, dtype=np.float64) * self._gain + self._bias).reshape(shape).astype(dtype)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, bool]:
        applied = self._apply(action)
        if self._pending:
            self._pending.append(applied)
            applied = self._pending.pop(0)
        obs, reward, terminated, truncated, info = self.env.step(applied)
        _check_step(self.domain.env_id, obs, reward, terminated, truncated)
        self.steps += 1
        self.reward += float(reward)
        self.last_reward = float(reward)
        if self._keep:
            self._seen.append(self._flat(obs))
        self._infos.append(info)
        self.terminated, self.truncated = bool(terminated), bool(truncated)
        if terminated or truncated:
            self.end_reason = "rest" if terminated else "timeout"
        return self._observe(obs), self.end_reason is not None

    def outcome(self) -> EpisodeOutcome:
        record: dict[str, float | None] = {"return": self.reward, "length": float(self.steps),
                                           "terminated": float(self.terminated), "truncated": float(self.truncated),
                                           "last_reward": self.last_reward}
        if not self.domain.image:
            record.update(observation_statistics(self._seen, self.domain.observation_layout))
        for k in self.domain.info_keys:
            total, peak, final = _info_statistics(self._infos, k)
            record.update({f"info.{k}.sum": total, f"info.{k}.max": peak, f"info.{k}.final": final})
        return EpisodeOutcome(record=record, reward=self.reward, length=self.steps, end_reason=self.end_reason or "error")

    def render(self) -> Any:
        return self.env.render()

    def close(self) -> None:
        for env, _, _, _ in self._envs.values():
            env.close()


def _check_observation(env_id: str, obs: Any, where: str) -> None:
    """Numbers, as Gymnasium's Box promises: an observation of strings is the environment's
    error, never a rollout the controller failed (nor one float() quietly reads). A Dict
    observation: numbers under every key."""
    if isinstance(obs, np.ndarray) and obs.dtype.kind in "biuf":
        return
    if isinstance(obs, dict):
        for key, value in obs.items():
            _check_observation(env_id, value, f"{where}[{key!r}]")
        return
    try:
        kind = np.asarray(obs).dtype.kind
    except (TypeError, ValueError):
        kind = "O"
    if kind not in "biuf":
        raise DomainError(expected(f"a numeric observation from {env_id}'s {where}", f"{type(obs).__name__} "
                                   f"{repr(obs)[:60]}"))


_FLAG_TYPES = frozenset({bool, np.bool_})
_REWARD_TYPES = frozenset({int, float, np.float64, np.float32, np.float16, np.int64, np.int32})


def _check_step(env_id: str, obs: Any, reward: Any, terminated: Any, truncated: Any) -> None:
    """What Gymnasium's step() promises (its env checker's own tests): terminated and truncated
    are booleans, the reward a real number (not a string float() would coerce). A step that
    breaks it is the domain's error (exit 2, named), never the controller's unsafe rollout."""
    if type(terminated) in _FLAG_TYPES and type(truncated) in _FLAG_TYPES and type(reward) in _REWARD_TYPES \
            and ((type(obs) is np.ndarray and obs.dtype.kind in "biuf") or type(obs) is dict):
        return  # every step of an honest env: five lookups, no call
    for name, flag in (("terminated", terminated), ("truncated", truncated)):
        if not isinstance(flag, (bool, np.bool_)):
            raise DomainError(expected(f"{name} as a bool from {env_id}'s step()",
                                       f"{type(flag).__name__} {repr(flag)[:60]}"))
    if isinstance(reward, (bool, np.bool_)) or not isinstance(reward, (int, float, np.integer, np.floating)):
        raise DomainError(expected(f"a number as the reward of {env_id}'s step()",
                                   f"{type(reward).__name__} {repr(reward)[:60]}"))
    _check_observation(env_id, obs, "step()")


def _info_statistics(infos: Sequence[Any], key: str) -> tuple[float, float | None, float | None]:
    """Sum, max and final value of ``info[key]`` over the steps where it is a number (the
    others are skipped; max and final are None when there was none), read once at the end of
    the episode. The sum adds in step order from 0.0, one addition at a time (not Python's
    ``sum``, which compensates from 3.12 on); the max is the first largest, NaN skipped, as a
    running ``max(peak, v)`` from −inf keeps it."""
    column = [info.get(key) for info in infos] if all(type(i) is dict for i in infos) else None
    if column and _FAST.issuperset(map(type, column)):  # every step a plain number: numpy, once
        seen = np.array(column, dtype=np.float64)
        with np.errstate(over="ignore", invalid="ignore"):  # inf and NaN as the loop below gives them, unannounced
            total = float(np.add.accumulate(np.concatenate(([0.0], seen)))[-1])  # sequential, as the loop below
        numbers = seen[~np.isnan(seen)]
        if not len(numbers):
            return total, -math.inf, float(seen[-1])
        peak = numbers.max()
        if peak == 0.0:  # the first largest, as max() keeps it: +0.0 or −0.0
            peak = numbers[np.flatnonzero(numbers == 0.0)[0]]
        return total, float(peak), float(seen[-1])
    values = [float(v) for info in infos if isinstance(info, dict)
              and isinstance(v := info.get(key), _NUMBERS)]
    if not values:
        return 0.0, None, None
    total = 0.0
    for v in values:
        total += v
    return total, max((v for v in values if v == v), default=-math.inf), values[-1]


#: What an info value must be to be a quantity: a number or a flag — numpy's ``bool_`` too
#: (highway-env's parking reports ``is_success`` as one), which is no ``np.number``.
_NUMBERS = (bool, int, float, np.number, np.bool_)
#: The value types read in one numpy conversion (every other number goes through float()).
_FAST = frozenset({float, int, bool, np.float64, np.float32, np.int64, np.int32, np.bool_})


class RandomAction:
    """A uniformly random action of the space each step, from the rollout's own generator."""

    name = "random"

    def __init__(self, space: ActionSpace, low: np.ndarray, high: np.ndarray) -> None:
        self.space, self.low, self.high = space, low, high
        self.action_dim = space.width

    def act(self, observations: np.ndarray, generators: Sequence[np.random.Generator] | None = None) -> np.ndarray:
        if generators is None:
            raise ValueError("the random controller needs one generator per observation row")
        if self.space.kind == "discrete":
            return np.array([[float(g.integers(0, self.space.n))] for g in generators]).reshape(-1, 1)
        return np.array([g.uniform(self.low, self.high) for g in generators]).reshape(-1, self.space.width)


class GymDomain:
    """A registered Gymnasium environment as a domain (see the module docstring)."""

    def __init__(self, env_id: str) -> None:
        self.env_id = env_id
        self.name = PREFIX + env_id
        env = _make(env_id)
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
            self._defaults = _numeric_attributes(env)
            self.mujoco = bool(_model_arrays(env))
            self.attributes = tuple(sorted(self._defaults))
            env.reset(seed=0)
            self._config = _numeric(_config(env))
            self._vehicles = _vehicle_parameters(env)
            _, _, _, _, info = env.step(env.action_space.sample())
            self.info_keys = tuple(sorted(k for k, v in (info or {}).items()
                                          if isinstance(k, str) and isinstance(v, _NUMBERS)))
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
        attrs = {f"attr.{k}": ParameterRange(description=f"env.unwrapped.{k} (default {v:g})")
                 for k, v in self._defaults.items()}
        config = {f"config.{k}": ParameterRange(description=f"env.unwrapped.config[{k!r}] (default {v:g})")
                  for k, v in self._config.items()}
        vehicles = {f"vehicles.{k}": ParameterRange(description=f"{k} of every other vehicle (default {v:g})")
                    for k, v in self._vehicles.items()}
        mujoco = {k: ParameterRange(0.0, 100.0, open_low=True, description=d) for k, (_, d) in MUJOCO.items()
                  } if self.mujoco else {}
        noise = {f"obs_noise.{k}": ParameterRange(0.0, 10.0, description=f"std of Gaussian noise on {k!r}'s components")
                 for k, _ in self.observation_layout or ()}
        image = IMAGE if self.image else {}
        return {**GENERIC, **image, **noise, **attrs, **config, **vehicles, **mujoco}

    def noise_scale(self, conditions: Mapping[str, Any]) -> Any:
        """The sensor noise's std: ``obs_noise`` (a number), or per component where a Dict
        observation's ``obs_noise.KEY`` sets a key's own."""
        noise = float(conditions.get("obs_noise", 0.0))
        if not self.observation_layout or not any(k.startswith("obs_noise.") for k in conditions):
            return noise
        return np.concatenate([np.full(size, float(conditions.get(f"obs_noise.{key}", noise)))
                               for key, size in self.observation_layout])

    def resolve_conditions(self, dist: ConditionDistribution) -> ConditionDistribution:
        made: dict[str, Any] = {k: m for k, m in dist.marginals.items() if k.startswith("make.")}
        for k, m in made.items():
            if not isinstance(m, Fixed):
                raise ConfigError(expected(f"{k} as a fixed value (a make keyword builds one environment per value)",
                                           m.describe()))
        if made:
            _make(self.env_id, **{k[5:]: m.value for k, m in made.items()}).close()  # refused here, not mid-campaign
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
        # A partial, not a lambda: the identity of a built-in that is not a class is its factory's
        # repr, and a lambda's repr holds a memory address (another identity in every process,
        # so a gym campaign of `random` could never be resumed, nor its CLI and API runs agree).
        return {"random": functools.partial(RandomAction, self.action_space, self._low, self._high)}


def gym_domain(spec: str) -> GymDomain:
    return GymDomain(spec[len(PREFIX):])
