"""Seeds, the batched rollout engine and the backends that run it."""

from clearance.evidence.records import RolloutResult
from clearance.rollout.backend import Backend
from clearance.rollout.engine import RolloutTask, run_inline, simulate
from clearance.rollout.local import LocalBackend, default_workers
from clearance.rollout.seeds import rollout_seeds

__all__ = ["Backend", "LocalBackend", "RolloutResult", "RolloutTask", "default_workers", "rollout_seeds", "run_inline", "simulate"]
