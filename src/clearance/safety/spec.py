"""Constraint language: |q − target| ≤ δ, q ≥ δ, q ≤ δ; all must hold."""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from clearance._files import example_file
from clearance._toml import read_toml
from clearance.errors import ConfigError, InvalidInputError, expected

KINDS = ("abs_max", "min", "max")
#: The lowest safety margin: a constraint missed by its whole bound (or with no value at all).
MARGIN_FLOOR = -1.0


@dataclass(frozen=True)
class Constraint:
    """One safety requirement S_j on a named quantity of the outcome record.

    ``kind = "abs_max"``: |q − target| ≤ bound; ``"min"``: q ≥ bound; ``"max"``: q ≤ bound.
    A missing or non-finite quantity fails the constraint (never passes by default).
    """

    name: str
    quantity: str
    kind: str
    bound: float
    target: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ConfigError(expected(f"constraint kind among {list(KINDS)}", self.kind))
        for label, v in (("bound", self.bound), ("target", self.target)):
            if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(float(v)):
                raise ConfigError(expected(f"a finite number for {self.name}.{label}", v))
        if self.kind == "abs_max" and self.bound < 0:
            raise ConfigError(expected(f"{self.name}.abs_max ≥ 0", self.bound))

    def holds(self, value: float | None) -> bool:
        if value is None or not math.isfinite(value):
            return False
        if self.kind == "abs_max":
            return abs(value - self.target) <= self.bound
        if self.kind == "min":
            return value >= self.bound
        return value <= self.bound

    def margin(self, value: float | None) -> float:
        """Signed distance to the limit in units of the bound (≥ 0 exactly when ``holds``):
        the continuous objective a falsification search descends before any failure is seen.

        Clipped at ``MARGIN_FLOOR``: a value a whole bound beyond its limit, or a missing one,
        is as failed as failing gets (a search needs where failure starts, not how deep it goes).
        """
        if value is None or not math.isfinite(value):
            return MARGIN_FLOOR
        scale = abs(self.bound) or 1.0
        if self.kind == "abs_max":
            gap = self.bound - abs(value - self.target)
        elif self.kind == "min":
            gap = value - self.bound
        else:
            gap = self.bound - value
        return max(MARGIN_FLOOR, gap / scale)

    def describe(self) -> dict[str, Any]:
        d: dict[str, Any] = {"name": self.name, "quantity": self.quantity, self.kind: self.bound}
        if self.kind == "abs_max":
            d["target"] = self.target
        return d

    def text(self) -> str:
        if self.kind == "abs_max":
            q = self.quantity if self.target == 0 else f"{self.quantity} − {self.target:g}"
            return f"|{q}| ≤ {self.bound:g}"
        return f"{self.quantity} {'≥' if self.kind == 'min' else '≤'} {self.bound:g}"


@dataclass(frozen=True)
class SafetySpec:
    """A set of constraints that must hold together (eq:joint_safe_event).

    >>> spec = SafetySpec("demo", (Constraint("speed", "v", "abs_max", 0.15),))
    >>> spec.evaluate({"v": 0.1})
    ({'speed': True}, True)
    """

    name: str
    constraints: tuple[Constraint, ...]

    def __post_init__(self) -> None:
        if not self.constraints:
            raise ConfigError(expected("at least one constraint in a safety spec", 0))
        names = [c.name for c in self.constraints]
        dup = next((n for n in names if names.count(n) > 1), None)
        if dup is not None:
            raise ConfigError(expected("distinct constraint names", dup))

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.constraints]

    @property
    def quantities(self) -> set[str]:
        return {c.quantity for c in self.constraints}

    def check_quantities(self, available: Sequence[str]) -> None:
        """Refuse a spec that names a quantity the domain's outcome record does not have."""
        missing = sorted(self.quantities - set(available))
        if missing:
            raise ConfigError(expected(f"spec quantities among {sorted(available)}", missing[0]))

    def evaluate(self, record: Mapping[str, float | None]) -> tuple[dict[str, bool], bool]:
        flags = {c.name: c.holds(record.get(c.quantity)) for c in self.constraints}
        return flags, all(flags.values())

    def margins(self, record: Mapping[str, float | None]) -> dict[str, float]:
        """Each constraint's ``Constraint.margin``; the rollout is safe exactly when all are ≥ 0."""
        return {c.name: c.margin(record.get(c.quantity)) for c in self.constraints}

    def margin(self, record: Mapping[str, float | None]) -> float:
        """The rollout's safety margin: the smallest constraint margin (< 0 exactly when unsafe,
        as the joint safe event of eq:joint_safe_event is the conjunction of the constraints)."""
        return min(self.margins(record).values())

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "constraints": [c.describe() for c in self.constraints]}


def parse_spec(name: str, entries: object) -> SafetySpec:
    """From a list of tables, each with name, quantity and exactly one of abs_max / min / max."""
    if not isinstance(entries, list) or not entries:
        raise ConfigError(expected("a non-empty list of [[constraint]] tables", entries))
    constraints = []
    for i, entry in enumerate(entries):
        if not isinstance(entry, Mapping):
            raise ConfigError(expected(f"constraint {i + 1} to be a table", entry))
        unknown = sorted(set(entry) - {"name", "quantity", "target", *KINDS})
        if unknown:
            raise ConfigError(expected(f"constraint keys among name, quantity, target, {', '.join(KINDS)}", unknown[0]))
        kinds = [k for k in KINDS if k in entry]
        if len(kinds) != 1:
            raise ConfigError(expected(f"exactly one of {', '.join(KINDS)} in constraint {i + 1}", kinds or "none"))
        quantity = entry.get("quantity")
        if not isinstance(quantity, str) or not quantity:
            raise ConfigError(expected(f"a quantity name in constraint {i + 1}", quantity))
        cname = entry.get("name", quantity)
        if not isinstance(cname, str) or not cname:
            raise ConfigError(expected(f"a constraint name in constraint {i + 1}", cname))
        if "target" in entry and kinds[0] != "abs_max":
            raise ConfigError(expected(f"target only with abs_max in constraint {cname!r}", kinds[0]))
        constraints.append(Constraint(cname, quantity, kinds[0], entry[kinds[0]], entry.get("target", 0.0)))
    return SafetySpec(name, tuple(constraints))


def load_spec_toml(path: str | Path) -> SafetySpec:
    """A TOML file of ``[[constraint]]`` tables (and optionally ``name = "..."``), or
    ``example:NAME``, a spec shipped in the package (``clearance examples`` lists them)."""
    path = Path(example_file("specs", path))
    data = read_toml(path, "spec", {"name", "constraint"})
    name = data.get("name", path.stem)
    if not isinstance(name, str):
        raise InvalidInputError(expected("name to be a string", name))
    return parse_spec(name, data.get("constraint"))
