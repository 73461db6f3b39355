"""Domains: everything environment-specific (env, conditions, outcome record, spec, controllers).

The rollout engine, ledger, rules and report only see the :class:`Domain` protocol.
"""

from clearance.domains.base import (
    ActionSpace,
    Domain,
    EndReason,
    EpisodeOutcome,
    EpisodeSimulator,
    load_conditions,
    resolve_with_base,
)
from clearance.domains.check import check_domain
from clearance.domains.registry import ENTRY_POINT_GROUP, get_domain, list_domains, register_domain

__all__ = ["ENTRY_POINT_GROUP", "ActionSpace", "Domain", "EndReason", "EpisodeOutcome", "EpisodeSimulator", "check_domain", "get_domain",
           "list_domains", "load_conditions", "register_domain", "resolve_with_base"]
