"""What a campaign runs, resolved once from plain values: the one pipeline of the CLI and the API.

``clearance validate --controller sb3:dqn.zip`` and ``clearance.validate("sb3:dqn.zip")`` ask the
same question, so they must resolve it the same way: which domain (``--domain``, else the
environment an RL Zoo run was trained on, else the lander), its discrete twin for a controller
that declares discrete actions, the conditions (the domain's default preset), the safety spec
(the domain's default) and the controller itself. A controller that runs user code is probed
in a child process exactly once: the same answer says which action space it declares (for the
twin) and who it is (for the ledger).

Nothing here reads an ``argparse.Namespace``: the CLI passes its options' values, the API its
arguments.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from clearance._files import expand_source
from clearance.campaign.settings import RunSettings
from clearance.conditions import ConditionDistribution
from clearance.domains import Domain, get_domain, load_conditions
from clearance.errors import ControllerLoadError, InvalidInputError, expected
from clearance.policies.base import LoadedController, declared_space
from clearance.policies.loader import check_fits, load_controller
from clearance.policies.source import runs_user_code
from clearance.runs.run_domain import domain_of_source
from clearance.safety import SafetySpec, load_spec_toml
from clearance.safety.check import SpecWarning, check_spec

#: The domain a controller is validated on when neither ``--domain`` nor its run folder says.
DEFAULT_DOMAIN = "lunar-lander"

Notes = Callable[[str], None]
Settings = TypeVar("Settings", bound=RunSettings)


@dataclass(frozen=True)
class CampaignInputs:
    """A campaign's inputs, resolved.

    Attributes:
        domain: the domain the rollouts run on.
        domain_ref: how the ledger names it (``lunar-lander-discrete``, ``gym:CartPole-v1``, ``pkg:factory``).
        conditions: the operating-condition distribution G.
        spec: the safety spec judging each rollout.
        controller: the controller and its identity (probed once when it runs user code).
    """

    domain: Domain
    domain_ref: str
    conditions: ConditionDistribution
    spec: SafetySpec
    controller: LoadedController

    def settings(self, kind: type[Settings], **how: Any) -> Settings:
        """These inputs run as ``kind`` (``CampaignSettings``, ``SearchSettings``), with ``how``
        (the seed, workers, backend, ledger; a campaign's rule): one way to compose them, for
        the CLI and the API alike."""
        return kind(domain=self.domain, domain_ref=self.domain_ref, conditions=self.conditions, spec=self.spec,
                    controller=self.controller, **how)


def resolve_domain(domain: str | Domain | None, source: Any = None, *, notes: Notes | None = None) -> tuple[Domain, str]:
    """The domain asked for, else the one ``source`` (an RL Zoo run folder) was trained on, else
    the lander; with the name the ledger records."""
    if isinstance(domain, Domain):
        return domain, domain.name
    if domain is not None and not isinstance(domain, str):
        raise InvalidInputError(expected("a domain name, module:factory or a Domain object", type(domain).__name__))
    if domain is not None and not domain.strip():
        raise InvalidInputError(expected("a domain name (clearance domains lists them)", domain))
    name = domain or (domain_of_source(str(source), notes) if isinstance(source, (str, Path)) else None)
    name = name or DEFAULT_DOMAIN
    return get_domain(name), name


def resolve_conditions(domain: Domain, conditions: str | Path | ConditionDistribution | None) -> ConditionDistribution:
    """A preset name, a TOML file or a distribution; None is the domain's own default preset."""
    if isinstance(conditions, ConditionDistribution):
        from clearance.domains.base import resolve

        return resolve(domain, conditions)
    chosen = conditions or getattr(domain, "default_conditions", None) or sorted(domain.presets())[0]
    return load_conditions(domain, str(chosen))


def resolve_spec(domain: Domain, spec: str | Path | SafetySpec | None, notes: Notes | None = None) -> SafetySpec:
    """A spec TOML or a SafetySpec (None: the domain's default), checked against the domain's
    quantities; ``notes`` hears of each constraint that cannot decide there (``spec_problems``)."""
    safety = domain.default_spec() if spec is None else spec if isinstance(spec, SafetySpec) else load_spec_toml(spec)
    safety.check_quantities(domain.outcome_quantities)
    if notes is not None:
        for problem in spec_problems(domain, safety):
            notes(f"spec {safety.name}: {problem.line()}")
    return safety


def spec_problems(domain: Domain, spec: SafetySpec) -> list[SpecWarning]:
    """The constraints of ``spec`` that cannot fail or cannot pass on ``domain``, as far as the
    ranges its quantities can take tell (a domain without ``quantity_ranges()`` tells nothing)."""
    ranges = getattr(domain, "quantity_ranges", None)
    return check_spec(spec, ranges()) if callable(ranges) else []


def resolve_inputs(source: Any, *, domain: str | Domain | None = None,
                   conditions: str | Path | ConditionDistribution | None = None,
                   spec: str | Path | SafetySpec | None = None, trust_model_code: bool = False,
                   vecnormalize: Any = None, call_timeout: float | None = None, memory_limit: int | None = None,
                   notes: Notes | None = None) -> CampaignInputs:
    """Resolve a campaign's inputs; ``notes`` receives the one-line remarks a user should see
    (the discrete twin chosen, an older environment version mapped to the current one)."""
    source = expand_source(source)  # demo:NAME, a policy shipped in the package
    base, domain_ref = resolve_domain(domain, source, notes=notes)
    # Conditions and spec first: a bad file is refused before any controller code is probed.
    dist, safety = resolve_conditions(base, conditions), resolve_spec(base, spec, notes)
    chosen, loaded = _controller_and_domain(source, base, twin_allowed=domain is None, trust=trust_model_code,
                                            vecnormalize=vecnormalize, call_timeout=call_timeout,
                                            memory_limit=memory_limit, notes=notes)
    if chosen is not base:  # the discrete twin: the same conditions and spec, resolved on it
        domain_ref = chosen.name
        dist, safety = resolve_conditions(chosen, conditions), resolve_spec(chosen, spec)
    return CampaignInputs(domain=chosen, domain_ref=domain_ref, conditions=dist, spec=safety, controller=loaded)


def _controller_and_domain(source: Any, base: Domain, *, twin_allowed: bool, trust: bool, vecnormalize: Any,
                           call_timeout: float | None, memory_limit: int | None, notes: Notes | None
                           ) -> tuple[Domain, LoadedController]:
    """Load the controller once; a controller declaring discrete actions moves to the domain's
    discrete twin (``lunar-lander-discrete``) unless the domain was named."""
    twin_name = getattr(base, "discrete_variant", None) if twin_allowed else None
    if isinstance(source, LoadedController):
        check_fits(source, base)
        return base, source
    if not isinstance(source, (str, Path)):
        from clearance.runs.objects import controller_from_object

        loaded = controller_from_object(source, base, vecnormalize)
    else:
        text = str(source)
        if not text:
            raise ControllerLoadError(expected("a controller specification", text))
        if twin_name and not runs_user_code(text, trust):
            # Read without running anything (a built-in's class, a zip's action_space field), so the
            # controller loads once, on the domain it is validated on.
            from clearance.policies.loader import controller_space

            space = controller_space(text, base, trust)
            base = _twin(base, twin_name, text, space, notes) if _is_discrete(space) else base
            twin_name = None
        # User code is probed once: the same answer says what it declares and who it is.
        loaded = load_controller(text, base, trust_model_code=trust,
                                 vecnormalize=None if vecnormalize is None else str(vecnormalize),
                                 call_timeout=call_timeout, memory_limit=memory_limit, check=False)
    space = loaded.declared[2] if loaded.declared is not None else declared_space(loaded.controller)
    chosen = _twin(base, twin_name, loaded.source, space, notes) if twin_name and _is_discrete(space) else base
    check_fits(loaded, chosen)
    return chosen, loaded


def _is_discrete(space: dict[str, Any] | None) -> bool:
    return space is not None and space.get("kind") == "discrete"


def _twin(base: Domain, twin_name: str, source: str, space: dict[str, Any] | None, notes: Notes | None) -> Domain:
    if notes is not None:
        notes(f"{source} gives discrete actions ({(space or {}).get('n')} choices): validating on {twin_name} (the "
              "same conditions and spec; --domain chooses otherwise)")
    return get_domain(twin_name)
