"""The probe: user code loaded once in a forked child, which answers what it is and exits.

The deciding process never imports a ``module:callable``, unpickles a trusted zip or opens an
ONNX session. It forks a child (``_child.run_in_child``: descriptors closed, stdout on stderr,
boxed), which loads the controller and answers its identity (name, SHA-256, kind, sizes, its
declared action space) or its load error as JSON; the parent checks the answer's shape and
keeps it as a frozen :class:`ProbeAnswer`. One probe per command (``runs/inputs.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from clearance._child import run_in_child
from clearance.errors import ControllerLoadError, RuntimeFailure, expected
from clearance.policies.base import CONTROLLER_KINDS, ControllerKind, LoadedController, declared_space
from clearance.policies.isolation.reference import PROBE_TIMEOUT, limit_threads


@dataclass(frozen=True)
class ProbeAnswer:
    """What a probed controller told about itself: its identity (name, SHA-256, kind, how it was
    loaded), sizes and declared action space, and — a built-in only — the digests it was
    recorded under before built-ins declared their identities."""

    name: str
    sha256: str
    kind: ControllerKind
    observation_dim: int | None
    action_dim: int | None
    options: dict[str, str]
    space: dict[str, Any] | None
    recorded_as: tuple[str, ...] = ()


def _load_for_probe(load: Callable[..., LoadedController], source: str, domain: Any, trust: bool,
                    vecnormalize: str | None) -> list[Any]:
    limit_threads()

    # The parent checks the answer against the domain (check_fits): a controller that declares
    # discrete actions is answered, so the parent can choose the domain's discrete twin.
    loaded = load(source, domain, trust_model_code=trust, vecnormalize=vecnormalize, check=False)
    c = loaded.controller
    return [loaded.name, loaded.sha256, loaded.kind, getattr(c, "observation_dim", None),
            getattr(c, "action_dim", None), dict(loaded.options), declared_space(c), list(loaded.recorded_as)]


def probe(load: Callable[..., LoadedController], source: str, domain: Any, trust_model_code: bool,
          vecnormalize: str | None = None) -> ProbeAnswer:
    """Load ``source`` with ``load`` (``loader.load_controller_here``, handed in: the loader calls the
    probe, and the probe does not import the loader) in a forked child; return what it answered,
    checked for shape."""
    answer = run_in_child(_load_for_probe, load, source, domain, trust_model_code, vecnormalize,
                          what=f"a controller that loads ({source})", timeout=PROBE_TIMEOUT,
                          error_class=ControllerLoadError)
    try:
        name, sha, kind, obs_dim, act_dim, options, space, recorded = answer
        if not all(isinstance(v, str) for v in (name, sha, kind)) or kind not in CONTROLLER_KINDS or not isinstance(
                options, dict) or not (space is None or isinstance(space, dict)) or not all(
                isinstance(d, str) for d in recorded):
            raise ValueError
    except (TypeError, ValueError):
        raise RuntimeFailure(expected(f"the controller {source} to answer in the probe protocol", "a malformed answer")) from None
    # Only a built-in was recorded under another digest (code the user runs has one identity).
    return ProbeAnswer(name, sha, kind, obs_dim, act_dim, {str(k): str(v) for k, v in options.items()}, space,
                       tuple(recorded) if kind == "builtin" else ())
