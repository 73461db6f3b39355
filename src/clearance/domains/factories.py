"""Where each domain comes from and how it is built in this process: the built-ins,
``register_domain``'s, packages' entry points, ``gym:ENV_ID`` and ``module:factory``
(``registry.get_domain`` decides which are built here and which are probed in a child)."""

from __future__ import annotations

from collections.abc import Callable
from importlib import metadata

from clearance._imports import import_attribute
from clearance.domains.base import Domain
from clearance.errors import ConfigError, InvalidInputError, expected

ENTRY_POINT_GROUP = "clearance.domains"


def _lunar_lander() -> Domain:
    from clearance.domains.lunar_lander import LunarLanderDomain

    return LunarLanderDomain()  # type: ignore[return-value]  # fixed-length tuple is a tuple[str, ...]


def _lunar_lander_discrete() -> Domain:
    from clearance.domains.lunar_lander import LunarLanderDiscreteDomain

    return LunarLanderDiscreteDomain()  # type: ignore[return-value]  # as above


def _cart_pole() -> Domain:
    from clearance.domains.cart_pole import CartPoleDomain

    return CartPoleDomain()


def _calibration() -> Domain:
    from clearance.domains.calibration import CalibrationDomain

    return CalibrationDomain()  # type: ignore[return-value]  # as above


_BUILTIN: dict[str, Callable[[], Domain]] = {"lunar-lander": _lunar_lander,
                                             "lunar-lander-discrete": _lunar_lander_discrete,
                                             "cart-pole": _cart_pole, "calibration": _calibration}


def register_domain(name: str, factory: Callable[[], Domain]) -> None:
    """Make ``factory`` findable as ``name`` in this process (tests, notebooks)."""
    _BUILTIN[name] = factory


def entry_point_domains() -> dict[str, metadata.EntryPoint]:
    """Domains other installed packages declare (group ``clearance.domains``)."""
    return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def in_process_domains() -> list[str]:
    """The domains built in this process without a probe: the built-ins and ``register_domain``'s."""
    return sorted(_BUILTIN)


def list_domains() -> list[str]:
    """Every domain name ``get_domain`` finds: built-ins, registered, from entry points."""
    return sorted(set(_BUILTIN) | set(entry_point_domains()))


def _factory(domain_name: str) -> Callable[[], object]:
    if domain_name in _BUILTIN:
        return _BUILTIN[domain_name]
    if domain_name.startswith("gym:"):
        from clearance.domains.gym_env import gym_domain

        return lambda: gym_domain(domain_name)
    plugins = entry_point_domains()
    if domain_name in plugins:
        try:
            return plugins[domain_name].load()
        except Exception as exc:  # noqa: BLE001 - a plug-in's import can raise anything
            raise ConfigError(expected(f"the entry point {plugins[domain_name].value} of domain {domain_name} to import",
                                       f"{exc.__class__.__name__}: {str(exc)[:160]}")) from None
    if ":" in domain_name:
        return import_attribute(domain_name, "domain")[1]
    raise InvalidInputError(expected(f"a domain among {list_domains()} or module:factory", domain_name))


def is_plugin(domain_name: str) -> bool:
    """Whether ``domain_name`` names code clearance did not write and was not handed in this process
    (an entry point, a ``module:factory``), rather than a built-in or registered domain."""
    return domain_name not in _BUILTIN


def make_domain(domain_name: str) -> Domain:
    """The domain ``domain_name`` built in this process (built-ins, registered ones, and children)."""
    factory = _factory(domain_name)
    try:
        domain = factory()
    except Exception as exc:  # noqa: BLE001 - a plug-in's factory can raise anything
        raise ConfigError(expected(f"the factory of domain {domain_name} to return a domain",
                                   f"{exc.__class__.__name__}: {str(exc)[:160]}")) from None
    if not isinstance(domain, Domain):
        raise ConfigError(expected("a factory returning the Domain protocol", type(domain).__name__))
    return domain
