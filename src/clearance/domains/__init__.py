"""Domains: everything environment-specific (env, conditions, outcome record, spec, controllers).

The rollout engine, ledger, rules and report only see the :class:`Domain` protocol.
"""

from clearance.domains.base import (
    Domain,
    EpisodeOutcome,
    EpisodeSimulator,
    get_domain,
    list_domains,
    load_conditions,
    register_domain,
    resolve_with_base,
)

__all__ = ["Domain", "EpisodeOutcome", "EpisodeSimulator", "get_domain", "list_domains", "load_conditions",
           "register_domain", "resolve_with_base"]
