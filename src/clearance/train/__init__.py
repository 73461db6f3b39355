"""Training the controller zoo with Stable-Baselines3 (imports torch lazily).

Nothing here is imported by validation: ``clearance validate`` on an exported policy
needs neither torch nor Stable-Baselines3.
"""

from clearance.train.steps import parse_steps

__all__ = ["parse_steps"]
