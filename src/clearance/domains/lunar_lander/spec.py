"""The landing safety spec: the six touchdown constraints (eq:safe_landing_event).

Defaults are the paper's tab:safety_thresholds, in normalized observation units:
|x − 0| ≤ 0.20, |vz| ≤ 0.15, |θ| ≤ 0.10, |vx − 0| ≤ 0.15, c_left ≥ 0.5, c_right ≥ 0.5.
"""

from __future__ import annotations

from clearance.safety import Constraint, SafetySpec

OUTCOME_QUANTITIES = ("x", "y", "vx", "vz", "theta", "omega", "c_left", "c_right")

PAPER_SPEC = SafetySpec(
    "paper",
    (
        Constraint("position", "x", "abs_max", 0.20, target=0.0),
        Constraint("vertical_speed", "vz", "abs_max", 0.15),
        Constraint("pitch", "theta", "abs_max", 0.10),
        Constraint("horizontal_speed", "vx", "abs_max", 0.15, target=0.0),
        Constraint("left_contact", "c_left", "min", 0.5),
        Constraint("right_contact", "c_right", "min", 0.5),
    ),
)
