"""Finding domains: the built-ins, ``register_domain``, packages' entry points, ``module:factory``.

A package provides a domain by declaring an entry point in the ``clearance.domains``
group whose value is a zero-argument factory returning a :class:`Domain`::

    [project.entry-points."clearance.domains"]
    pendulum = "my_package.pendulum:make_domain"

``clearance domains`` then lists it and ``--domain pendulum`` finds it. Entry points are
read when a name is looked up, not at import.
"""

from __future__ import annotations

from clearance.domains.base import Domain
from clearance.domains.factories import (
    ENTRY_POINT_GROUP,
    entry_point_domains,
    in_process_domains,
    is_plugin,
    list_domains,
    make_domain,
    register_domain,
)
from clearance.domains.probed import ProbedDomain
from clearance.errors import InvalidInputError, expected


def get_domain(domain_name: str = "lunar-lander") -> Domain:
    """A domain by name (built-in, registered or an entry point), ``gym:ENV_ID``, or ``module:factory``.

    A plug-in domain (entry point, ``module:factory``) comes back as a
    :class:`~clearance.domains.probed.ProbedDomain`: loaded and described in a child, so none
    of its code runs in this process (issue 25).
    """
    if not isinstance(domain_name, str) or not domain_name:
        raise InvalidInputError(expected(f"a domain among {list_domains()} or module:factory", domain_name))
    if is_plugin(domain_name):
        if domain_name not in entry_point_domains() and ":" not in domain_name:  # (gym:ENV_ID has one)
            raise InvalidInputError(expected(f"a domain among {list_domains()} or module:factory", domain_name))
        return ProbedDomain(domain_name)
    return make_domain(domain_name)


__all__ = ["ENTRY_POINT_GROUP", "entry_point_domains", "get_domain", "in_process_domains", "is_plugin", "list_domains",
           "make_domain", "register_domain"]
