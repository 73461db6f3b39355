"""Rule files: a decision rule, and how it was designed, in TOML (``--rule-file``).

::

    rule = "bayes"
    p0 = 0.95
    tau_accept = 0.974128
    tau_reject = 0.225
    min_rollouts = 4
    max_rollouts = 171
    prior_alpha = 1.0
    prior_beta = 1.0

    [design]          # written by `clearance design`; informational, never read back as a rule
    alpha = 0.05
    ...

Any rule of the registry can be written (``rule = "sprt"`` with its own parameters); the
file is read with the same checks as the command-line options. The rule's keys may also sit
in a ``[rule]`` table (``[rule]`` then ``rule = "boundary"``, ``max_rollouts = …``). A boundary
table (``clearance design --family optimal``) holds its two rows as arrays::

    rule = "boundary"
    p0 = 0.95
    max_rollouts = 171
    approve_max_failures = [-1, -1, …]   # a(n), n = 1 … N: approve when F_n ≤ a(n)
    reject_min_failures = [2, 3, …]      # r(n): reject when F_n ≥ r(n)
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from clearance._files import write_text_atomically
from clearance._toml import read_toml
from clearance.errors import ConfigError, expected
from clearance.stats.rules import RULES, DecisionRule, rule_from_description

#: Keys a rule file may hold besides its rule's parameters.
EXTRA_KEYS = {"rule", "design"}
#: Array items per line in a written rule file (a boundary table's rows are N long).
_PER_LINE = 20


def load_rule_file(path: str | Path) -> tuple[DecisionRule, dict[str, Any]]:
    """The rule in ``path`` and its ``[design]`` table (empty when absent)."""
    path = Path(path)
    allowed = set(EXTRA_KEYS)
    for cls in RULES.values():
        allowed |= _parameter_names(cls)
    data = _flattened(read_toml(path, "rule", allowed), allowed, path)
    if not isinstance(data.get("rule", "bayes"), str):
        raise ConfigError(expected(f"rule = a name among {list(RULES)} in {path}", data["rule"]))
    design = data.pop("design", {})
    if not isinstance(design, dict):
        raise ConfigError(expected("[design] to be a table in the rule file", type(design).__name__))
    name = data.get("rule", "bayes")
    if name not in RULES:
        raise ConfigError(expected(f"rule among {list(RULES)} in {path}", name))
    return rule_from_description(data), design


def _flattened(data: dict[str, Any], allowed: set[str], path: Path) -> dict[str, Any]:
    """The rule's keys at the top level, whether they were there or in a ``[rule]`` table."""
    table = data.get("rule")
    if not isinstance(table, dict):
        return data
    unknown = sorted(set(table) - (allowed - {"design"}))
    if unknown:
        raise ConfigError(expected(f"only rule parameters in the [rule] table of {path}", unknown[0]))
    clash = sorted((set(table) - {"rule"}) & (set(data) - {"rule"}))
    if clash:
        raise ConfigError(expected(f"each rule parameter once in {path} (top level or [rule])", clash[0]))
    rest = {k: v for k, v in data.items() if k != "rule"}
    return {**rest, "rule": table.get("rule", "bayes"), **{k: v for k, v in table.items() if k != "rule"}}


def _parameter_names(cls: type[DecisionRule]) -> set[str]:
    import inspect

    names = set(inspect.signature(cls.__init__).parameters) - {"self", "prior"}
    if "prior" in inspect.signature(cls.__init__).parameters:
        names |= {"prior_alpha", "prior_beta"}
    if cls.name == "success-run":
        names.add("rollouts")
    return names


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ConfigError(expected("finite numbers in a rule file", value))
        return repr(float(value))  # a numpy float64 is a float whose repr names numpy
    if isinstance(value, str):
        escaped = value.replace("\\", "\\\\").replace('"', '\\"')
        return f'"{escaped}"'
    if isinstance(value, (list, tuple)):
        items = [_toml_value(v) for v in value]
        if len(items) <= _PER_LINE:
            return "[" + ", ".join(items) + "]"
        lines = [", ".join(items[i:i + _PER_LINE]) for i in range(0, len(items), _PER_LINE)]
        return "[\n    " + ",\n    ".join(lines) + ",\n]"
    raise ConfigError(expected("numbers, strings or lists in a rule file", type(value).__name__))


def rule_file_text(rule: DecisionRule, design: dict[str, Any] | None = None, comment: str = "") -> str:
    lines = [f"# {line}" for line in comment.splitlines()]
    lines += [f"{k} = {_toml_value(v)}" for k, v in rule.describe().items()]
    if design:
        lines += ["", "[design]"]
        for k, v in design.items():
            if isinstance(v, dict):
                continue  # nested tables go below
            lines.append(f"{k} = {_toml_value(v)}")
        for k, v in design.items():
            if isinstance(v, dict):
                lines += ["", f"[design.{k}]", *(f"{kk} = {_toml_value(vv)}" for kk, vv in v.items())]
    return "\n".join(lines) + "\n"


def write_rule_file(path: str | Path, text: str, force: bool = False) -> None:
    """Write atomically; refuse to replace an existing file unless ``force``."""
    path = Path(path)
    if path.exists() and not force:
        raise ConfigError(expected(f"a new file for the rule (or --force to replace {path})", "an existing file"))
    if not path.parent.is_dir():
        raise ConfigError(expected("an existing directory for the rule file", str(path.parent)))
    try:
        write_text_atomically(path, text)
    except OSError as exc:
        raise ConfigError(expected(f"a writable rule file {path}", exc.__class__.__name__)) from None
