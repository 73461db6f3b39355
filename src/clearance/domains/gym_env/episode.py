"""One slot of a ``gym:`` domain: an environment per distinct ``make.*`` value, the rollout's
conditions applied at its start (``appliers.py``, ``perturbations.py``), Gymnasium's step
checked against what it promises, and the episode's quantities read at its end."""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from clearance.domains.base import EpisodeOutcome
from clearance.domains.gym_env.appliers import APPLIERS, make_keywords, values_of
from clearance.domains.gym_env.make import make_env
from clearance.domains.gym_env.perturbations import Perturbations
from clearance.domains.observations import flatten_dict, observation_statistics
from clearance.errors import DomainError, expected

if TYPE_CHECKING:
    from clearance.domains.gym_env.domain import GymDomain

#: End reasons of every gym: domain: Gymnasium's own two (an error is the protocol's).
TERMINATED, TRUNCATED = "terminated", "truncated"


def _same(obs: Any) -> Any:
    return obs


class GymSimulator:
    """One slot: an environment per distinct ``make.*`` value, ζ applied at each start."""

    def __init__(self, domain: GymDomain, render_mode: str | None = None) -> None:
        self.domain, self.render_mode = domain, render_mode
        #: Per ``make.*`` value: the env and what each applier found in it as built (each env
        #: restored to its own build: a slot alternating two values mixes nothing).
        self._envs: dict[tuple, tuple[Any, tuple[Any, ...]]] = {}

    def _env(self, conditions: Mapping[str, Any]) -> tuple[Any, tuple[Any, ...]]:
        kwargs = make_keywords(conditions)
        key = tuple(sorted(kwargs.items()))
        if key not in self._envs:
            env = make_env(self.domain.env_id, self.render_mode, **kwargs)
            self._envs[key] = (env, tuple(a.built(env) for a in APPLIERS))
        return self._envs[key]

    def start(self, conditions: Mapping[str, Any], env_seed: int, noise_rng: np.random.Generator) -> np.ndarray:
        self.env, built = self._env(conditions)
        values = [values_of(a, conditions) for a in APPLIERS]
        for applier, as_built, mine in zip(APPLIERS, built, values):
            applier.before_reset(self.env, as_built, mine)
        box = self.env.action_space  # through three wrappers' properties: looked up once, not every step
        self._seen_by = Perturbations(conditions, self.domain.noise_scale(conditions), self.domain.image,
                                      (box.shape, box.dtype) if self.domain.action_space.kind == "box" else None,
                                      self.domain.zero_action(), noise_rng)
        obs, info = self.env.reset(seed=int(env_seed))
        check_observation(self.domain.env_id, obs, "reset()")
        layout = self.domain.observation_layout
        self._flat = _same if layout is None else functools.partial(flatten_dict, layout=layout)
        for applier, mine in zip(APPLIERS, values):
            applier.after_reset(self.env, mine)
        self.steps, self.reward, self.last_reward = 0, 0.0, 0.0
        self.end_reason: str | None = None
        self.terminated = self.truncated = False
        # The true observations, kept as they come; their statistics are taken once, at the end
        # (a step then costs a list append: CartPole's step itself is ~10 µs).
        self._keep = not self.domain.image  # an image's frames are not kept: it has no per-pixel quantities
        self._seen: list[Any] = [self._flat(obs)] if self._keep else []
        self._infos: list[Any] = []  # each step's info, read once at the end (Hopper reports 8 keys a step)
        return self._seen_by.observe(self._flat(obs))

    def step(self, action: np.ndarray) -> tuple[np.ndarray, bool]:
        obs, reward, terminated, truncated, info = self.env.step(self._seen_by.act(action))
        check_step(self.domain.env_id, obs, reward, terminated, truncated)
        self.steps += 1
        self.reward += float(reward)
        self.last_reward = float(reward)
        flat = self._flat(obs)
        if self._keep:
            self._seen.append(flat)
        self._infos.append(info)
        self.terminated, self.truncated = bool(terminated), bool(truncated)
        if terminated or truncated:  # both at once: the task's end, not the limit's
            self.end_reason = TERMINATED if terminated else TRUNCATED
        return self._seen_by.observe(flat), self.end_reason is not None

    def outcome(self) -> EpisodeOutcome:
        record: dict[str, float | None] = {"return": self.reward, "length": float(self.steps),
                                           "terminated": float(self.terminated), "truncated": float(self.truncated),
                                           "last_reward": self.last_reward}
        if not self.domain.image:
            record.update(observation_statistics(self._seen, self.domain.observation_layout))
        for k in self.domain.info_keys:
            total, peak, final = info_statistics(self._infos, k)
            record.update({f"info.{k}.sum": total, f"info.{k}.max": peak, f"info.{k}.final": final})
        return EpisodeOutcome(record=record, reward=self.reward, length=self.steps, end_reason=self.end_reason or "error")

    def render(self) -> Any:
        return self.env.render()

    def close(self) -> None:
        for env, _ in self._envs.values():
            env.close()


def check_observation(env_id: str, obs: Any, where: str) -> None:
    """Numbers, as Gymnasium's Box promises: an observation of strings is the environment's
    error, never a rollout the controller failed (nor one float() quietly reads). A Dict
    observation: numbers under every key."""
    if isinstance(obs, np.ndarray) and obs.dtype.kind in "biuf":
        return
    if isinstance(obs, dict):
        for key, value in obs.items():
            check_observation(env_id, value, f"{where}[{key!r}]")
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


def check_step(env_id: str, obs: Any, reward: Any, terminated: Any, truncated: Any) -> None:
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
    check_observation(env_id, obs, "step()")


def info_statistics(infos: Sequence[Any], key: str) -> tuple[float, float | None, float | None]:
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
              and isinstance(v := info.get(key), NUMBERS)]
    if not values:
        return 0.0, None, None
    total = 0.0
    for v in values:
        total += v
    return total, max((v for v in values if v == v), default=-math.inf), values[-1]


#: What an info value must be to be a quantity: a number or a flag — numpy's ``bool_`` too
#: (highway-env's parking reports ``is_success`` as one), which is no ``np.number``.
NUMBERS = (bool, int, float, np.number, np.bool_)
#: The value types read in one numpy conversion (every other number goes through float()).
_FAST = frozenset({float, int, bool, np.float64, np.float32, np.int64, np.int32, np.bool_})
