"""The grammar of operating conditions, parsed in one place: a ``[conditions]`` table of
parameters (each a marginal: ``distribution.py``), ``[[scenario]]`` tables of a mixture
(``mixture.py``), a conditions TOML file of either, and a recorded distribution (a ledger's
``describe()``, a mixture's included)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from clearance._toml import read_toml
from clearance.conditions.distribution import ConditionDistribution, parse_marginal
from clearance.conditions.mixture import ALLOCATIONS, CYCLE_KEY, MIXTURE_KEY, Mixture
from clearance.errors import ConfigError, expected


def parse_distribution(name: str, table: Mapping[str, Any]) -> ConditionDistribution:
    """From a mapping ``{parameter: spec}`` (the ``[conditions]`` table of a TOML file), or a
    recorded mixture's (``conditions/mixture.py``)."""
    if not isinstance(table, Mapping):
        raise ConfigError(expected("a table of condition parameters", table))
    if MIXTURE_KEY in table:
        return parse_mixture(name, table)
    return ConditionDistribution(name, {str(k): parse_marginal(str(k), v) for k, v in table.items()})


def load_distribution_toml(path: str | Path) -> ConditionDistribution:
    """A TOML file with a ``[conditions]`` table (and optionally ``name = "..."``)."""
    path = Path(path)
    data = read_toml(path, "conditions", {"name", "base", "conditions", "scenario", "allocation"})
    if ("conditions" in data) == ("scenario" in data):
        raise ConfigError(expected("a [conditions] table or [[scenario]] tables (one of the two)", f"{path}"))
    name = data.get("name", path.stem)
    if not isinstance(name, str):
        raise ConfigError(expected("name to be a string", name))
    base = data.get("base")
    if base is not None and not isinstance(base, str):
        raise ConfigError(expected("base to be a preset name", base))
    if "allocation" in data and "scenario" not in data:
        raise ConfigError(expected("allocation only beside [[scenario]] tables", f"{path} with [conditions]"))
    if "scenario" in data:
        return parse_scenarios(name, data["scenario"], base, data.get("allocation", "weights"))
    dist = parse_distribution(name, data["conditions"])
    return ConditionDistribution(dist.name, dist.marginals, base=base)


def parse_mixture(name: str, table: Mapping[str, Any]) -> Mixture:
    """A recorded mixture: ``describe()["parameters"]`` (its components, and its allocation)."""
    parts, cycle = table[MIXTURE_KEY], table.get(CYCLE_KEY, False)
    if not isinstance(cycle, bool):
        raise ConfigError(expected("a recorded allocation: true or false", cycle))
    if not isinstance(parts, list) or not all(isinstance(p, Mapping) for p in parts):
        raise ConfigError(expected("a list of mixture components", type(parts).__name__))
    try:
        components = [parse_distribution(str(p["name"]), p["parameters"]) for p in parts]
        return Mixture.of(name, components, [p["weight"] for p in parts], [p["label"] for p in parts], cycle=cycle,
                          seeds=[p.get("seeds", []) for p in parts])
    except KeyError as exc:
        raise ConfigError(expected("mixture components with label, weight, name and parameters",
                                   f"missing {exc}")) from None


def parse_scenarios(name: str, table: Any, base: str | None, allocation: Any = "weights") -> Mixture:
    """``[[scenario]]`` tables of a conditions TOML (name, weight, conditions, seeds), and its ``allocation``."""
    if not isinstance(table, list) or not table:
        raise ConfigError(expected("[[scenario]] tables", type(table).__name__))
    if allocation not in ALLOCATIONS:
        raise ConfigError(expected(f"allocation among {list(ALLOCATIONS)}", allocation))
    components, weights, labels, seeds = [], [], [], []
    for i, entry in enumerate(table):
        if not isinstance(entry, Mapping) or set(entry) - {"name", "weight", "conditions", "seeds"}:
            raise ConfigError(expected("a scenario of name, weight, conditions and seeds",
                                       sorted(entry) if isinstance(entry, Mapping) else entry))
        label = entry.get("name", f"scenario {i + 1}")
        if not isinstance(label, str) or not label.strip():
            raise ConfigError(expected("a scenario name (a string)", label))
        components.append(ConditionDistribution(label, parse_distribution(label, entry.get("conditions", {})).marginals,
                                                base=base))
        weights.append(entry.get("weight", 1.0))
        labels.append(label)
        seeds.append(entry.get("seeds", []))
    return Mixture.of(name, components, weights, labels, base, resolved=False, cycle=allocation == "cycle",
                      seeds=seeds)
