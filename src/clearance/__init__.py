"""clearance: Bayesian deployment approval of learned controllers from finite rollouts.

Importing the package is cheap: the statistics core needs only numpy and scipy, and
nothing here imports gymnasium or torch.
"""

from __future__ import annotations

__version__ = "0.1.0"

from clearance.errors import ClearanceError, InvalidInputError

__all__ = ["ClearanceError", "InvalidInputError", "__version__"]
