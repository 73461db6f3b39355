"""Resolve a controller source (what ``--controller`` names) to a loaded controller with its identity.

Specifications: a built-in name of the domain (``tuned-heuristic``); a directory in the
exported format (``models/ppo-7M``); an RL Zoo run folder (``logs/ppo/<Env>_1``);
``sb3:PATH.zip`` (or a path ending in .zip; its ``vecnormalize.pkl`` and config.yml are
found where RL Zoo puts them); ``onnx:FILE`` (or a path ending in .onnx);
``module:callable`` (a Controller, a class or factory returning one, an object with
SB3's ``predict(obs, deterministic=True)``, or a plain function ``f(observations) -> actions``).

The identity (SHA-256) covers every file the controller is built from. A
``module:callable`` adapter that reads files of its own declares them (module attribute
``CLEARANCE_IDENTITY`` or controller attribute ``clearance_identity``: a list of paths, or
a digest string); otherwise its identity is its source file only, and ``--resume``
refuses it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from clearance._files import expand_source
from clearance.errors import ControllerLoadError, expected
from clearance.policies.base import LoadedController, declared_space
from clearance.policies.formats import FORMATS
from clearance.policies.source import ControllerSource, runs_user_code

if TYPE_CHECKING:
    from clearance.domains.base import Domain


def load_controller(source: str, domain: Domain, *, trust_model_code: bool = False,
                    vecnormalize: str | None = None, call_timeout: float | None = None,
                    memory_limit: int | None = None, check: bool = True) -> LoadedController:
    """The controller ``source`` with its identity, for the deciding process.

    Built-in, exported and plain SB3 controllers are our own code and load here. A
    controller that runs user code is probed in a child process and comes back as a
    :class:`ControllerRef` that each worker loads itself (``policies/isolation/``).
    ``vecnormalize`` names a statistics file for an SB3 zip (else it is found where RL Zoo
    puts it). ``check=False`` leaves checking that it fits the domain to the caller
    (``check_fits``), who may choose another domain from what it declares. ``demo:NAME`` is
    a policy shipped in the package.
    """
    source = expand_source(source)  # type: ignore[assignment]  # a str stays a str
    if not isinstance(source, str) or not source:
        raise ControllerLoadError(expected("a controller specification", source))
    from clearance.domains.probed import is_probed

    parsed = ControllerSource.parse(source, domain.builtin_controllers())
    # A plug-in domain's built-in controller is its code too: probed and run like user code.
    if not (is_probed(domain) if parsed.kind == "builtin" else parsed.runs_user_code(trust_model_code)):
        return _load_parsed(parsed, domain, trust_model_code, vecnormalize, check)
    from clearance.policies.isolation import CALL_TIMEOUT, MEMORY_LIMIT, ControllerRef
    from clearance.policies.isolation.probe import probe

    answer = probe(load_controller_here, source, domain, trust_model_code, vecnormalize)
    ref = ControllerRef(source, trust_model_code, vecnormalize, call_timeout or CALL_TIMEOUT, memory_limit or MEMORY_LIMIT)
    loaded = LoadedController(ref, answer.name, answer.sha256, source, answer.kind, answer.options,
                              declared=(answer.observation_dim, answer.action_dim, answer.space),
                              recorded_as=answer.recorded_as)
    if check:
        check_fits(loaded, domain)
    return loaded


def load_controller_here(source: str, domain: Domain, *, trust_model_code: bool = False,
                         vecnormalize: str | None = None, check: bool = True) -> LoadedController:
    """Load ``source`` in this process (workers, probes, and our own controllers)."""
    return _load_parsed(ControllerSource.parse(source, domain.builtin_controllers()), domain, trust_model_code,
                        vecnormalize, check)


def _load_parsed(parsed: ControllerSource, domain: Domain, trust_model_code: bool, vecnormalize: str | None,
                 check: bool) -> LoadedController:
    if vecnormalize is not None and parsed.zip is None:
        raise ControllerLoadError(expected("--vecnormalize with an SB3 zip (sb3:PATH.zip)", parsed.text))
    loaded = FORMATS[parsed.kind].load(parsed, domain, trust_model_code, vecnormalize)
    if check:
        check_fits(loaded, domain)
    network = numpy_forward(loaded.controller)
    if network is not None:
        loaded.options["forward"] = network.forward
    return loaded


def numpy_forward(controller: Any) -> Any:
    """The numpy network inside ``controller`` (through normalization and frame-stack wrappers),
    whose arithmetic a campaign records; None for other controllers."""
    seen = 0
    while controller is not None and seen < 8:
        if callable(getattr(controller, "set_forward", None)) and isinstance(getattr(controller, "forward", None), str):
            return controller
        controller, seen = getattr(controller, "inner", None), seen + 1
    return None


def match_forward(loaded: LoadedController, recorded: dict[str, Any]) -> None:
    """Compute ``loaded`` in the arithmetic ``recorded`` (a campaign's controller record) was
    computed in: a campaign recorded before the portable forward pass holds no ``forward``
    and was computed with ``einsum-1`` — its audit, replay and resume use that, so evidence
    of one campaign never mixes two arithmetics."""
    from clearance.errors import LedgerError
    from clearance.policies.arithmetic import FORWARDS, LEGACY

    target = numpy_forward(loaded.controller)
    if target is None:
        return
    want = recorded.get("forward", LEGACY)
    if want not in FORWARDS:
        raise LedgerError(expected(f"a forward pass this clearance computes ({', '.join(FORWARDS)})",
                                   f"a campaign computed with {want!r}"))
    target.set_forward(want)
    loaded.options["forward"] = want


def check_recorded_code(domain_ref: str, recorded: dict[str, Any], named: Sequence[str] = (),
                        trust_ledger_code: bool = False, trust_model_code: bool = False) -> None:
    """Refuse to import what a ledger names — a ``module:factory`` domain, a ``module:callable``
    (or unpickled, or ONNX) controller — unless the user named the same thing on the command line
    (``named``) or passed ``--trust-ledger-code``: a ledger is data, and a re-chained ledger can
    name any module (audit, replay)."""
    from clearance.errors import LedgerError

    spec = recorded.get("spec", "")
    # gym:ENV_ID names a registered environment, not a module (gym:pkg:ID would import pkg).
    names_module = ":" in (domain_ref[4:] if domain_ref.startswith("gym:") else domain_ref)
    code = [("domain", domain_ref)] if names_module else []
    if isinstance(spec, str) and (recorded.get("kind") in ("module", "onnx") or runs_user_code(spec, trust_model_code)):
        code.append(("controller", spec))
    for what, name in code:
        if not trust_ledger_code and name not in named:
            raise LedgerError(expected(f"--{what} {name} on the command line (or --trust-ledger-code) to import the "
                                       f"code this ledger names", f"a ledger naming {what} {name}"))


def load_recorded_controller(recorded: dict[str, Any], domain: Any, *, trust_model_code: bool = False,
                             what: str = "the campaign") -> LoadedController:
    """The controller a campaign recorded (its source and load options), refused unless its
    identity is still the recorded SHA-256 (replay, audit)."""
    from clearance.errors import LedgerError

    loaded = load_controller(recorded["spec"], domain, trust_model_code=trust_model_code,
                             vecnormalize=recorded.get("vecnormalize"))
    if not loaded.is_recorded(recorded["sha256"]):
        raise LedgerError(expected(f"the controller {what} ran (sha256 {recorded['sha256'][:12]}…)",
                                   f"{recorded['spec']} with sha256 {loaded.sha256[:12]}…"))
    match_forward(loaded, recorded)
    return loaded


def check_fits(loaded: LoadedController, domain: Any) -> None:
    """Refuse a controller whose observation or action size, or declared action space (discrete
    or continuous), does not fit the domain."""
    if loaded.declared is not None:
        obs_dim, act_dim, space = loaded.declared
        check_dims(loaded.name, obs_dim, act_dim, domain, space)
        return
    c = loaded.controller
    check_dims(loaded.name, getattr(c, "observation_dim", None), getattr(c, "action_dim", None), domain,
               declared_space(c))
    check_layout(loaded.name, c, domain)


def check_layout(name: str, controller: Any, domain: Any) -> None:
    """A policy on Dict observations reads them key by key in its own layout: the domain's
    must be the same keys, sizes and order (a vector of the same size is another controller)."""
    from clearance.domains.base import observation_layout

    mine, theirs = observation_layout(controller), observation_layout(domain)
    if mine is not None and mine != theirs:
        shown = ", ".join(f"{k}:{n}" for k, n in theirs) if theirs else f"a vector of {domain.observation_dim}"
        raise ControllerLoadError(expected(f"a controller for {domain.name}'s observations ({shown})",
                                           f"{name} taking {', '.join(f'{k}:{n}' for k, n in mine)}"))


def controller_space(source: str, domain: Any, trust_model_code: bool = False) -> dict[str, Any] | None:
    """The action space ``source`` declares, found without running its code in this process
    where possible: a built-in's class, an SB3 zip's (or RL Zoo folder's) ``action_space``
    field, an exported policy's output; user code is probed in a child. None when it
    declares only a size, or cannot be read (the load that follows says why)."""
    from clearance.errors import ClearanceError

    try:
        parsed = ControllerSource.parse(source, domain.builtin_controllers())
        if parsed.kind != "builtin" and parsed.runs_user_code(trust_model_code):
            from clearance.policies.isolation.probe import probe

            return probe(load_controller_here, source, domain, trust_model_code).space
        return FORMATS[parsed.kind].declared_space(parsed, domain)
    except (ClearanceError, OSError, ValueError, TypeError):
        return None


def check_space(name: str, declared: dict[str, Any] | None, domain: Any) -> None:
    from clearance.domains.base import ActionSpace, action_space_of

    if declared is None:
        return
    mine, theirs = ActionSpace.from_json(declared), action_space_of(domain)
    if theirs is not None and (mine.kind != theirs.kind or (mine.kind == "discrete" and mine.n != theirs.n)):
        raise ControllerLoadError(expected(f"a controller for {theirs.describe()} actions ({domain.name})",
                                           f"{name} giving {mine.describe()}"))


def check_dims(name: str, obs_dim: Any, act_dim: Any, domain: Any, space: dict[str, Any] | None = None) -> None:
    check_space(name, space, domain)
    if obs_dim is not None and obs_dim != domain.observation_dim:
        raise ControllerLoadError(expected(f"a controller for {domain.observation_dim}-dimensional observations",
                                           f"{name} taking {obs_dim}"))
    if act_dim is not None and act_dim != domain.action_dim:
        raise ControllerLoadError(expected(f"a controller with {domain.action_dim}-dimensional actions",
                                           f"{name} giving {act_dim}"))
