"""Controllers: the protocol and the loaders (built-in, exported MLP, SB3 zip, module:callable)."""

from clearance.policies.base import Controller, LoadedController
from clearance.policies.loader import load_controller
from clearance.policies.mlp import MLPPolicy, load_exported

__all__ = ["Controller", "LoadedController", "MLPPolicy", "load_controller", "load_exported"]
