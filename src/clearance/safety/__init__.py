"""Safety specifications: named constraints over an outcome record → pass/fail flags.

Generic (eq:safe_landing_event, eq:joint_safe_event): a rollout is safe only if every
constraint holds; each constraint is a bound on one named quantity of the outcome record.
"""

from clearance.safety.spec import Constraint, SafetySpec, load_spec_toml, parse_spec

__all__ = ["Constraint", "SafetySpec", "load_spec_toml", "parse_spec"]
