"""Plug-in domains as the deciding process sees them: a snapshot probed in a child.

A domain from an entry point or a ``module:factory`` is code the gate did not write; its
import, its factory, ``presets()`` or ``resolve_conditions`` could end the deciding process
with ``os._exit(0)`` — a gate's exit 0 without an approve. So that process never runs any
of it (DESIGN, Processes). A forked child (``clearance._child``) loads the domain and
answers, in JSON, with what the CLI, campaign, ledger and report read: name, sizes,
outcome quantities, presets, parameter ranges, default spec, built-in controller names.
:class:`ProbedDomain` serves that snapshot in the deciding process; ``resolve_conditions``
runs in a child per call. In any other process (a worker, a controller process, a probe),
the same object loads the real domain and delegates to it: the simulator runs in workers
as before. A call that would run domain code in the deciding process (``make_simulator``)
is refused there, so such a path cannot creep back in unnoticed.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import asdict
from typing import Any

from clearance._child import run_in_child
from clearance.conditions import ConditionDistribution, ParameterRange
from clearance.conditions.files import parse_distribution
from clearance.domains.base import ERROR, ActionSpace, EndReason, action_space_of, end_reasons_of, observation_layout
from clearance.domains.factories import make_domain
from clearance.domains.nuisance import NuisanceBins, NuisanceComponent, nuisance_bins_of, nuisance_components_of
from clearance.errors import ConfigError, RuntimeFailure, expected
from clearance.safety import SafetySpec
from clearance.safety.spec import parse_spec

#: Seconds a plug-in domain has to load and describe itself, or to answer one call.
DOMAIN_TIMEOUT = 120.0

_LOADED: dict[str, Any] = {}


def load_here(domain_name: str) -> Any:
    """The real domain ``domain_name`` in this process (a child, a worker), loaded once."""
    if domain_name not in _LOADED:
        _LOADED[domain_name] = make_domain(domain_name)
    return _LOADED[domain_name]


def _distribution_json(dist: ConditionDistribution) -> dict[str, Any]:
    return {**dist.describe(), "base": dist.base}


def _distribution(data: Any) -> ConditionDistribution:
    if not isinstance(data, dict) or not isinstance(data.get("name"), str):
        raise ConfigError(expected("a condition distribution from the domain", type(data).__name__))
    dist = parse_distribution(data["name"], data.get("parameters", {}))
    base = data.get("base")
    return ConditionDistribution(dist.name, dist.marginals, base=base if isinstance(base, str) else None)


def _describe(domain_name: str) -> dict[str, Any]:
    """In the child: everything the deciding process may read of the domain, as JSON."""
    import sys

    d = load_here(domain_name)
    doc = (type(d).__doc__ or sys.modules[type(d).__module__].__doc__ or "").strip().splitlines()
    presets = d.presets()
    if not isinstance(presets, Mapping) or not all(isinstance(p, ConditionDistribution) for p in presets.values()):
        raise ConfigError(expected("presets() a mapping of name → ConditionDistribution", type(presets).__name__))
    return {
        "name": d.name, "observation_dim": d.observation_dim, "action_dim": d.action_dim,
        "outcome_quantities": list(d.outcome_quantities),
        "presets": {str(k): _distribution_json(v) for k, v in presets.items()},
        "ranges": {str(k): asdict(r) for k, r in d.parameter_ranges().items()},
        "spec": _spec_or_refusal(d),
        "controllers": sorted(str(k) for k in d.builtin_controllers()),
        "default_conditions": getattr(d, "default_conditions", None),
        "action_space": space.as_json() if (space := action_space_of(d)) is not None else None,
        "description": doc[0] if doc else "",
        "quantity_ranges": {str(k): [float(lo), float(hi)] for k, (lo, hi) in d.quantity_ranges().items()}
        if callable(getattr(d, "quantity_ranges", None)) else {},
        "observation_layout": [[str(k), int(n)] for k, n in layout] if (layout := observation_layout(d)) else None,
        "max_episode_steps": getattr(d, "max_episode_steps", None),
        "observation_dtype": getattr(d, "observation_dtype", None),
        "observation_shape": list(shape) if (shape := getattr(d, "observation_shape", None)) else None,
        "end_reasons": {k: [r.meaning, r.truncated] for k, r in declared.items() if k != ERROR}
        if (declared := end_reasons_of(d)) else None,
        "renamed_end_reasons": {str(k): str(v) for k, v in dict(getattr(d, "renamed_end_reasons", None) or {}).items()},
        "nuisance_components": [c.describe() for c in nuisance_components_of(d)],
        "nuisance_bins": bins.as_json() if (bins := nuisance_bins_of(d)) is not None else None,
    }


def _quantity_ranges(data: Any) -> dict[str, tuple[float, float]]:
    """What the child said each quantity's range is: pairs of numbers lo ≤ hi (anything else is dropped)."""
    out: dict[str, tuple[float, float]] = {}
    for k, v in (data.items() if isinstance(data, dict) else ()):
        if (isinstance(v, list) and len(v) == 2 and all(type(x) in (int, float) for x in v) and v[0] <= v[1]):
            out[str(k)] = (float(v[0]), float(v[1]))
    return out


def _spec_or_refusal(d: Any) -> dict[str, Any]:
    """The default spec, or why there is none (``gym:`` domains: the user must say what is safe)."""
    try:
        return dict(d.default_spec().describe())
    except ConfigError as exc:
        return {"refusal": str(exc)}


def _resolve(domain_name: str, data: dict[str, Any]) -> dict[str, Any]:
    return _distribution_json(load_here(domain_name).resolve_conditions(_distribution(data)))


def _not_here(name: str) -> Callable[[], Any]:
    def refuse() -> Any:
        raise RuntimeFailure(expected(f"the built-in controller {name} of a plug-in domain to be built in a "
                                      "child process", "a call in the deciding process"))
    return refuse


class ProbedDomain:
    """A plug-in domain: its snapshot in the deciding process, the real domain anywhere else."""

    def __init__(self, domain_name: str) -> None:
        self.domain_name = domain_name
        self._owner: int | None = os.getpid()
        snap = run_in_child(_describe, domain_name, what=f"the domain {domain_name} to load and describe itself",
                            timeout=DOMAIN_TIMEOUT)
        try:
            self.name = str(snap["name"])
            self.observation_dim = _size(snap["observation_dim"], "observation_dim")
            self.action_dim = _size(snap["action_dim"], "action_dim")
            self.outcome_quantities = tuple(str(q) for q in snap["outcome_quantities"])
            self._presets = {k: _distribution(v) for k, v in snap["presets"].items()}
            self._ranges = {k: ParameterRange(**v) for k, v in snap["ranges"].items()}
            self._refusal = snap["spec"].get("refusal")
            self._spec = None if self._refusal else parse_spec(str(snap["spec"]["name"]), snap["spec"]["constraints"])
            self._controllers = [str(c) for c in snap["controllers"]]
            default = snap.get("default_conditions")
            self.default_conditions = default if isinstance(default, str) else None
            self.description = str(snap.get("description", ""))
            self._quantity_ranges = _quantity_ranges(snap.get("quantity_ranges", {}))
            space = snap.get("action_space")
            self.action_space = ActionSpace.from_json(space) if space is not None else None
            layout = snap.get("observation_layout")
            self.observation_layout = tuple((str(k), _size(n, "observation_layout")) for k, n in layout) \
                if layout else None
            steps = snap.get("max_episode_steps")
            self.max_episode_steps = _size(steps, "max_episode_steps") if steps is not None else None
            self.observation_dtype = str(snap.get("observation_dtype") or "float32")
            shape = snap.get("observation_shape")
            self.observation_shape = tuple(_size(n, "observation_shape") for n in shape) if shape else None
            reasons = snap.get("end_reasons")
            self.end_reasons = {str(k): EndReason(str(m), bool(t)) for k, (m, t) in reasons.items()} if reasons else None
            self.renamed_end_reasons = {str(k): str(v) for k, v in (snap.get("renamed_end_reasons") or {}).items()}
            self.nuisance_components = tuple(NuisanceComponent.from_json(c) for c in snap.get("nuisance_components") or ())
            bins = snap.get("nuisance_bins")
            self.nuisance_bins = NuisanceBins.from_json(bins) if bins is not None else None
        except (KeyError, TypeError, AttributeError, ValueError) as exc:
            raise ConfigError(expected(f"the domain {domain_name} to describe itself in the protocol",
                                       f"{exc.__class__.__name__}: {exc}"[:200])) from None

    # -- where it runs -----------------------------------------------------------------
    def _deciding(self) -> bool:
        return self._owner == os.getpid()

    def real(self) -> Any:
        """The domain itself; never in the deciding process."""
        if self._deciding():
            raise RuntimeFailure(expected(f"the code of domain {self.domain_name} to run in a worker or a child",
                                          "a call in the deciding process"))
        return load_here(self.domain_name)

    def __getstate__(self) -> dict[str, Any]:
        # A copy shipped elsewhere (a Ray worker) is never the deciding process, whatever its pid.
        return {**self.__dict__, "_owner": None}

    # -- the Domain protocol -----------------------------------------------------------
    def presets(self) -> Mapping[str, ConditionDistribution]:
        return self._presets if self._deciding() else self.real().presets()

    def parameter_ranges(self) -> Mapping[str, ParameterRange]:
        return self._ranges if self._deciding() else self.real().parameter_ranges()

    def default_spec(self) -> SafetySpec:
        if not self._deciding():
            return self.real().default_spec()
        if self._spec is None:
            raise ConfigError(str(self._refusal)[:2000])
        return self._spec

    def builtin_controllers(self) -> Mapping[str, Callable[[], Any]]:
        if self._deciding():
            return {name: _not_here(name) for name in self._controllers}
        return self.real().builtin_controllers()

    def quantity_ranges(self) -> dict[str, tuple[float, float]]:
        return dict(self._quantity_ranges)

    def resolve_conditions(self, dist: ConditionDistribution) -> ConditionDistribution:
        if not self._deciding():
            return self.real().resolve_conditions(dist)
        return _distribution(run_in_child(_resolve, self.domain_name, _distribution_json(dist),
                                          what=f"the domain {self.domain_name} to resolve conditions {dist.name}",
                                          timeout=DOMAIN_TIMEOUT))

    def make_simulator(self, render_mode: str | None = None) -> Any:
        return self.real().make_simulator(render_mode)


def _check(domain_name: str) -> None:
    from clearance.domains.check import check_domain

    check_domain(load_here(domain_name))


def check_in_child(domain_name: str, timeout: float = DOMAIN_TIMEOUT) -> None:
    """``check_domain`` on the plug-in domain ``domain_name``, in a child with ``timeout`` seconds in all."""
    from clearance.domains.check import DomainCheckError

    run_in_child(_check, domain_name, what=f"the check of domain {domain_name} to finish", timeout=timeout,
                 error_class=DomainCheckError)


def _size(value: Any, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(expected(f"{what} a positive int", value))
    return value


def is_probed(domain: Any) -> bool:
    return isinstance(domain, ProbedDomain)
