"""The identity of a built-in controller: what it declares, not the text of its source.

A built-in of clearance's own domains declares ``LAW`` (the name of the control law),
``LAW_VERSION`` (raised whenever the law computes anything differently) and its ``GAINS``; its
identity is the SHA-256 of those with the factory's arguments (a random action's space and
bounds, a calibration candidate's number). So a law may be refactored — moved, renamed, shared
— without becoming another controller, and a changed gain always is one.

A built-in of a plug-in domain declares nothing the identity trusts: its identity stays the
source of its class and of every class it inherits from (the user's code is what it runs).

Ledgers recorded before built-ins declared their identities hold the source digests of that
time: :data:`~clearance.policies.recorded_identities.RECORDED_AS` maps each declared identity
to them, so those ledgers still resume and audit clean (a law whose version is raised maps to
nothing: its old rows were another controller).
"""

from __future__ import annotations

import functools
import inspect
import json
from typing import Any

import numpy as np

from clearance.policies.base import sha256_text

#: Where a declaration is trusted: clearance's own built-ins only.
OWN = "clearance."


def builtin_identity(factory: Any) -> str:
    """SHA-256 of a built-in's declaration (clearance's own), else of its code."""
    declared = declaration(factory)
    if declared is not None:
        return sha256_text(json.dumps(declared, sort_keys=True, separators=(",", ":")))
    return source_identity(factory)


def declaration(factory: Any) -> dict[str, Any] | None:
    """What a built-in of clearance's own declares (None: it declares nothing, or is not ours)."""
    cls, args, keywords = (factory.func, factory.args, factory.keywords) if isinstance(factory, functools.partial) \
        else (factory, (), {})
    law, version = getattr(cls, "LAW", None), getattr(cls, "LAW_VERSION", None)
    if not inspect.isclass(cls) or not cls.__module__.startswith(OWN) or not isinstance(law, str) \
            or isinstance(version, bool) or not isinstance(version, int):
        return None
    return {"law": law, "version": version, "gains": _plain(getattr(cls, "GAINS", None) or {}),
            "arguments": [_plain(a) for a in args], "keywords": {k: _plain(v) for k, v in sorted(keywords.items())}}


def recorded_as(factory: Any) -> tuple[str, ...]:
    """The digests this same controller was recorded under before it declared its identity."""
    from clearance.policies.recorded_identities import RECORDED_AS, legacy_random_action

    if declaration(factory) is None:
        return ()
    return RECORDED_AS.get(builtin_identity(factory), ()) + legacy_random_action(factory)


def source_identity(factory: Any) -> str:
    """SHA-256 of a built-in's code: the source of its class and of every class it inherits from,
    so a changed law is another controller even when a subclass only sets gains (a factory that
    is not a class: its ``repr``)."""
    if not inspect.isclass(factory):
        return sha256_text(repr(factory))
    parts = []
    for cls in factory.__mro__:
        if cls is object:
            continue
        try:
            parts.append(inspect.getsource(cls))
        except (OSError, TypeError):  # a class without Python source (a C extension type)
            parts.append(f"{cls.__module__}.{cls.__qualname__}")
    return sha256_text("\n".join(parts))


def _plain(value: Any) -> Any:
    """A declaration's value as JSON: floats exactly (repr round-trips), arrays as lists."""
    if hasattr(value, "as_json"):
        return value.as_json()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value
