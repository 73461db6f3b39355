"""The domain protocol: what the engine, ledger and report may rely on (the registry is
``domains/registry.py``; ``domains/check.py`` checks a plug-in against this protocol).

Documented the way Gymnasium documents ``Env``: every attribute below is read by code
outside the domain, and nothing else is."""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from clearance.conditions import ConditionDistribution, ParameterRange
from clearance.errors import ConfigError, expected
from clearance.safety import SafetySpec

#: The one end reason the protocol itself gives: the rollout raised (its controller, or the
#: simulator), whatever the domain. Every other end reason is the domain's own word.
ERROR = "error"
_WORD = re.compile(r"[a-z][a-z0-9_]{0,31}")


@dataclass(frozen=True)
class EndReason:
    """One way a domain's episode may end (``Domain.end_reasons`` maps its name to this).

    ``truncated``: a limit ended the episode, not the task's own terminal state (Gymnasium's
    truncation: the time limit), so a learner must not read it as terminal."""

    meaning: str
    truncated: bool = False


def end_reasons_of(domain: Any) -> dict[str, EndReason] | None:
    """The end reasons a domain declares, with the protocol's ``error`` (None: it declares none)."""
    declared = getattr(domain, "end_reasons", None)
    if not declared:
        return None
    if not isinstance(declared, Mapping) or not all(isinstance(k, str) and _WORD.fullmatch(k)
                                                    and isinstance(v, EndReason) for k, v in declared.items()):
        raise ConfigError(expected(f"end_reasons of the {getattr(domain, 'name', '?')} domain as a mapping of "
                                   "lower-case words to EndReason", repr(declared)[:80]))
    return {**dict(declared),
            ERROR: EndReason("the rollout raised: its controller or the simulator (the row's error says which)")}


def renamed_end_reason(domain: Any, recorded: str) -> str:
    """What a row recorded by an earlier version of the domain calls ``recorded`` now."""
    return str(dict(getattr(domain, "renamed_end_reasons", None) or {}).get(recorded, recorded))


def end_reason_problem(domain: Any, reason: Any) -> str | None:
    """What is wrong with an outcome's end reason (None: nothing): one the domain declares, or,
    for a domain that declares none, a lower-case word (the ledger records it as given)."""
    declared = end_reasons_of(domain)
    if declared is not None:
        return None if isinstance(reason, str) and reason in declared else f"an end reason among {sorted(declared)}"
    if isinstance(reason, str) and _WORD.fullmatch(reason):
        return None
    return "an end reason: a lower-case word (a-z, 0-9, _; at most 32 characters)"


@dataclass(frozen=True)
class ActionSpace:
    """What a row of actions holds: one of ``n`` choices (Gymnasium's ``Discrete(n)``, given as
    one integer-valued number) or a vector of ``dim`` numbers (a ``Box``)."""

    kind: str  # "discrete" | "box"
    n: int = 0
    dim: int = 0

    @property
    def width(self) -> int:
        """Numbers per action row."""
        return 1 if self.kind == "discrete" else self.dim

    def describe(self) -> str:
        return f"Discrete({self.n})" if self.kind == "discrete" else f"Box({self.dim})"

    def as_json(self) -> dict[str, Any]:
        return {"kind": self.kind, "n": self.n, "dim": self.dim}

    @staticmethod
    def from_json(data: Any) -> ActionSpace:
        if not isinstance(data, dict) or data.get("kind") not in ("discrete", "box"):
            raise ConfigError(expected("an action space (discrete or box)", data))
        return ActionSpace(str(data["kind"]), int(data.get("n", 0)), int(data.get("dim", 0)))


def action_space_of(obj: Any) -> ActionSpace | None:
    """The action space a domain or controller declares: its ``action_space`` (an
    :class:`ActionSpace` or a Gymnasium ``Discrete``/``Box``), else a ``Box`` of its
    ``action_dim`` (None when it declares neither)."""
    space: Any = getattr(obj, "action_space", None)
    if isinstance(space, ActionSpace):
        return space
    kind = type(space).__name__
    if kind == "Discrete":
        return ActionSpace("discrete", n=int(space.n))
    if kind == "Box":
        return ActionSpace("box", dim=int(np.prod(space.shape)))
    dim = getattr(obj, "action_dim", None)
    return ActionSpace("box", dim=int(dim)) if isinstance(dim, int) and not isinstance(dim, bool) else None


def observation_layout(obj: Any) -> tuple[tuple[str, int], ...] | None:
    """The Dict observation layout a domain or controller declares (None: a vector)."""
    layout = getattr(obj, "observation_layout", None)
    return tuple((str(k), int(n)) for k, n in layout) if layout else None


@dataclass
class EpisodeOutcome:
    """What a finished rollout produced, read from the true simulator state."""

    record: dict[str, float | None]
    reward: float
    length: int
    end_reason: str
    extra: dict[str, Any] = field(default_factory=dict)


@runtime_checkable
class EpisodeSimulator(Protocol):
    """One reusable environment slot of a worker: start an episode, step it, read the outcome.

    Attributes read by the engine (duck-typed, not part of the structural check):

    - ``steps`` (int): steps taken in the current episode (the error record's length);
    - ``reward`` (float): reward accumulated so far (the error record's reward);
    - ``render()`` → an RGB array, only with ``make_simulator(render_mode="rgb_array")`` (replay GIFs);
    - ``render_sparsely()``, optional: frames will be taken at a few steps only (a failure's still),
      so rendering state that ages only as frames are drawn is left out (LunarLander's exhaust);
    - ``close()``, optional: called when a worker retires the slot;
    - ``steer(steering)``, optional (a domain with ``nuisance_bins``): draw the next episode's movable
      per-step nuisance by a ``domains.nuisance.Steering``, and report its ``PathStatistics`` in the
      outcome's ``extra["nuisance"]``.

    ``start`` may be called again after an episode ended (slots are reused). Every random
    draw comes from ``env_seed`` and ``noise_rng``, never a global generator.
    """

    def start(self, conditions: Mapping[str, Any], env_seed: int, noise_rng: np.random.Generator) -> np.ndarray:
        """Reset for operating condition ζ; return the observation the controller sees."""

    def step(self, action: np.ndarray) -> tuple[np.ndarray, bool]:
        """Advance one step; return (observation seen by the controller, episode over)."""

    def outcome(self) -> EpisodeOutcome:
        """The outcome record of the finished episode."""


@runtime_checkable
class Domain(Protocol):
    """Everything environment-specific. The engine, ledger, rules and report see only this.

    - ``name``: how the ledger records it (and ``--domain`` finds it, for a registered one);
    - ``observation_dim`` / ``action_dim``: the controller's input and output sizes;
    - ``outcome_quantities``: the keys of :attr:`EpisodeOutcome.record` a safety spec may name;
    - ``presets()``: named operating-condition distributions (``--conditions NAME``);
    - ``parameter_ranges()``: every condition parameter with its admissible range (TOML files
      are checked against it);
    - ``resolve_conditions(dist)``: fill a distribution from its base preset and check it;
    - ``default_spec()``: the safety spec used without ``--spec``;
    - ``make_simulator(render_mode)``: a fresh :class:`EpisodeSimulator` slot;
    - ``builtin_controllers()``: name → zero-argument factory of a controller;
    - ``default_conditions`` (optional attribute): the preset used without ``--conditions``;
    - ``action_space`` (optional attribute): an :class:`ActionSpace` (or a Gymnasium
      ``Discrete``/``Box``); without it, a ``Box`` of ``action_dim``. A ``Discrete(n)`` domain has
      ``action_dim`` 1 and its simulator's ``step`` gets a row holding one integer in 0 … n − 1:
      a controller's action outside the space is that rollout's error, never clipped;
    - ``discrete_variant`` (optional attribute): the name of this domain's discrete-action
      twin, used when a discrete controller is validated without ``--domain``;
    - ``observation_layout`` (optional attribute): a Dict observation's ``((key, size), …)`` in
      the order its components are flattened (``domains/observations.py``); a controller that
      declares a layout must declare this one;
    - ``max_episode_steps`` / ``observation_dtype`` (optional attributes): the registered time
      limit and the observations' dtype name, read by a time-feature wrapper;
    - ``observation_shape`` (optional attribute): the observation's shape before it is flattened
      (an image's (H, W, C)), read by a pixel policy;
    - ``end_reasons`` (optional attribute): every :attr:`EpisodeOutcome.end_reason` the simulator
      gives, name → :class:`EndReason` (the protocol adds only ``error``); without it any
      lower-case word is recorded as given;
    - ``renamed_end_reasons`` (optional attribute): an end reason earlier versions recorded →
      the name it has now, so an audit or replay of an old row compares like with like;
    - ``nuisance_components`` / ``nuisance_bins`` (optional attributes): the nuisance by role, and
      how the steps of its movable per-step component are binned (``domains/nuisance.py``).
    """

    name: str
    observation_dim: int
    action_dim: int
    #: Named quantities of the outcome record a safety spec may constrain.
    outcome_quantities: tuple[str, ...]

    def presets(self) -> Mapping[str, ConditionDistribution]: ...
    def parameter_ranges(self) -> Mapping[str, ParameterRange]: ...
    def resolve_conditions(self, dist: ConditionDistribution) -> ConditionDistribution: ...
    def default_spec(self) -> SafetySpec: ...
    def make_simulator(self, render_mode: str | None = None) -> EpisodeSimulator: ...
    def builtin_controllers(self) -> Mapping[str, Callable[[], Any]]: ...


def resolve_with_base(dist: ConditionDistribution, presets: Mapping[str, ConditionDistribution],
                      ranges: Mapping[str, ParameterRange], default_base: str = "nominal") -> ConditionDistribution:
    """Fill ``dist`` from its base preset (``base = "…"`` in a file, else ``default_base``) and check
    every parameter against the domain's ranges: what most domains' ``resolve_conditions`` needs."""
    base = dist.base or default_base
    if base not in presets:
        raise ConfigError(expected(f"base among {sorted(presets)}", base))
    return dist.validate(ranges, defaults=presets[base].marginals)


class PresetDomain:
    """The four Domain methods that only hand out module constants — ``PRESETS``, ``RANGES``,
    ``SPEC`` and ``BASE`` (the preset a conditions file starts from): a domain class sets them
    and adds its name, sizes, simulator and controllers."""

    PRESETS: Mapping[str, ConditionDistribution]
    RANGES: Mapping[str, ParameterRange]
    SPEC: SafetySpec
    BASE = "nominal"

    def presets(self) -> Mapping[str, ConditionDistribution]:
        return self.PRESETS

    def parameter_ranges(self) -> Mapping[str, ParameterRange]:
        return self.RANGES

    def resolve_conditions(self, dist: ConditionDistribution) -> ConditionDistribution:
        return resolve_with_base(dist, self.PRESETS, self.RANGES, self.BASE)

    def default_spec(self) -> SafetySpec:
        return self.SPEC


def load_conditions(domain: Domain, name_or_path: str) -> ConditionDistribution:
    """A preset of ``domain`` by name, a TOML file resolved against the domain's presets, or
    ``example:NAME``, a conditions file shipped in the package."""
    from pathlib import Path

    from clearance._files import example_file
    from clearance.conditions import load_distribution_toml

    presets = domain.presets()
    if name_or_path in presets:
        return resolve(domain, presets[name_or_path])
    path = Path(example_file("conditions", name_or_path))
    if path.suffix != ".toml" and not path.exists():
        raise ConfigError(expected(f"conditions among {sorted(presets)} or a .toml file", name_or_path))
    return resolve(domain, load_distribution_toml(path))


def resolve(domain: Domain, dist: ConditionDistribution) -> ConditionDistribution:
    """``dist`` resolved by the domain: a mixture (scenarios, regimes) component by component,
    each filled from its base preset and checked as any distribution is."""
    from clearance.conditions import Mixture

    if isinstance(dist, Mixture):
        return dist.with_components([domain.resolve_conditions(c) for c in dist.components])
    return domain.resolve_conditions(dist)
