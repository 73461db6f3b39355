"""``check_domain``: does a plug-in domain honour the protocol the engine relies on?

In the spirit of Gymnasium's ``check_env``: it reads every attribute the engine, ledger and
report read, resolves every preset, builds every built-in controller, and runs a short
episode per preset twice with the same seeds (a rollout must be a pure function of its
seeds). The first problem is raised as :class:`DomainCheckError` ("expected …, got …").
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from clearance.conditions import ConditionDistribution
from clearance.domains.base import Domain, EpisodeOutcome, EpisodeSimulator, end_reason_problem
from clearance.errors import ConfigError, expected

#: Steps of the check episode: enough to reach an outcome in most domains, bounded for slow ones.
CHECK_STEPS = 2000


class DomainCheckError(ConfigError):
    """A domain breaks the protocol (exit 2)."""


def _fail(what: str, got: Any) -> None:
    raise DomainCheckError(expected(what, got))


def _check_attributes(domain: Any) -> None:
    if not isinstance(domain, Domain):
        missing = [a for a in ("name", "observation_dim", "action_dim", "outcome_quantities", "presets",
                               "parameter_ranges", "resolve_conditions", "default_spec", "make_simulator",
                               "builtin_controllers") if not hasattr(domain, a)]
        _fail("an object with the Domain protocol's attributes", f"{type(domain).__name__} without {missing}")
    if not isinstance(domain.name, str) or not domain.name:
        _fail("a non-empty str name", domain.name)
    for attr in ("observation_dim", "action_dim"):
        value = getattr(domain, attr)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            _fail(f"{attr} a positive int", value)
    q = domain.outcome_quantities
    if not isinstance(q, tuple) or not q or not all(isinstance(x, str) for x in q):
        _fail("outcome_quantities a non-empty tuple of str", q)


def _check_presets(domain: Any) -> dict[str, ConditionDistribution]:
    presets = domain.presets()
    if not isinstance(presets, Mapping) or not presets:
        _fail("presets() a non-empty mapping of name → ConditionDistribution", type(presets).__name__)
    resolved = {}
    for name, dist in presets.items():
        if not isinstance(dist, ConditionDistribution):
            _fail(f"preset {name!r} a ConditionDistribution", type(dist).__name__)
        resolved[name] = domain.resolve_conditions(dist)
    default = getattr(domain, "default_conditions", None)
    if default is not None and default not in presets:
        _fail(f"default_conditions among {sorted(presets)}", default)
    if not isinstance(domain.parameter_ranges(), Mapping):
        _fail("parameter_ranges() a mapping", type(domain.parameter_ranges()).__name__)
    return resolved


def _episode(domain: Any, sim: EpisodeSimulator, controller: Any, dist: ConditionDistribution, seed: int
             ) -> EpisodeOutcome:
    rng = np.random.default_rng(seed)
    zeta = dist.sample(np.random.default_rng(seed + 1))
    obs = np.asarray(sim.start(zeta, seed, rng), dtype=np.float64)
    gens = [np.random.default_rng(seed + 2)]
    for _ in range(CHECK_STEPS):
        if obs.shape != (domain.observation_dim,) or not np.all(np.isfinite(obs)):
            _fail(f"finite observations of shape ({domain.observation_dim},)", f"{obs.shape} {obs[:4]}")
        action = np.asarray(controller.act(obs[None, :], gens), dtype=np.float64)
        if action.shape != (1, domain.action_dim):
            _fail(f"a built-in controller giving actions of shape (1, {domain.action_dim})", action.shape)
        stepped = sim.step(action[0])
        if not (isinstance(stepped, tuple) and len(stepped) == 2):
            _fail("step(action) → (observation, done)", type(stepped).__name__)
        obs, done = np.asarray(stepped[0], dtype=np.float64), bool(stepped[1])
        if done:
            break
    for attr in ("steps", "reward"):
        if not hasattr(sim, attr):
            _fail(f"a simulator with a {attr!r} attribute (error records read it)", type(sim).__name__)
    return sim.outcome()


def _check_outcome(domain: Any, out: Any, quantities: set[str]) -> None:
    if not isinstance(out, EpisodeOutcome):
        _fail("outcome() an EpisodeOutcome", type(out).__name__)
    if (problem := end_reason_problem(domain, out.end_reason)) is not None:
        _fail(problem, out.end_reason)
    missing = sorted(quantities - set(out.record))
    if missing:
        _fail("an outcome record holding every quantity the default spec names", f"no {missing[0]!r}")


class _Zeros:
    def __init__(self, width: int) -> None:
        self.width = width

    def act(self, observations: np.ndarray, generators: Any = None) -> np.ndarray:
        return np.zeros((len(observations), self.width))


def check_domain(domain: Any, *, seed: int = 0) -> None:
    """Raise :class:`DomainCheckError` at the first way ``domain`` breaks the protocol.

    Args:
        domain: the object a domain factory returned.
        seed: seeds of the check episodes.

    Raises:
        DomainCheckError: naming what was expected and what the domain gave.
    """
    _check_attributes(domain)
    presets = _check_presets(domain)
    try:
        spec: Any = domain.default_spec()
    except ConfigError:  # no default spec (gym:ENV_ID): the user says what is safe
        spec = None
    if spec is not None:
        spec.check_quantities(domain.outcome_quantities)
    quantities = spec.quantities if spec is not None else set()
    builtins = domain.builtin_controllers()
    if not isinstance(builtins, Mapping):
        _fail("builtin_controllers() a mapping of name → factory (it may be empty)", type(builtins).__name__)
    controllers = {name: factory() for name, factory in builtins.items()}
    for name, c in controllers.items():
        if not callable(getattr(c, "act", None)):
            _fail(f"built-in controller {name!r} with act(observations, generators)", type(c).__name__)
    # A domain without built-ins (every controller comes from outside) is checked with zeros:
    # action 0 of a Discrete space, the zero vector of a Box.
    controller = next(iter(controllers.values()), None) or _Zeros(domain.action_dim)
    sim = domain.make_simulator()
    for name, dist in presets.items():
        first = _episode(domain, sim, controller, dist, seed)
        _check_outcome(domain, first, quantities)
        again = _episode(domain, sim, controller, dist, seed)  # the same slot, reused, same seeds
        if (again.record, again.length, again.end_reason) != (first.record, first.length, first.end_reason):
            _fail(f"the same outcome from the same seeds (preset {name!r}, a reused slot)",
                  f"{first.end_reason}/{first.length} then {again.end_reason}/{again.length}")
    close = getattr(sim, "close", None)
    if callable(close):
        close()
