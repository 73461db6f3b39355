"""What is run, where it is stored and how: the settings every campaign shares, composed.

A validation campaign and a search campaign run the same thing the same way: a controller on a
domain under G, judged by a spec, from one master seed, on a backend, into a ledger. That part
is :class:`RunSettings`, checked once; :class:`CampaignSettings` adds what decides (the rule,
fixed or sequential, errors, resume, pausing) and ``search.runner.SearchSettings`` adds the
search's own stream. Both name their campaign the same way (:meth:`RunSettings.identity`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from clearance.conditions import ConditionDistribution
from clearance.domains.base import Domain
from clearance.errors import InvalidInputError, IsolationError, expected
from clearance.evidence.matching import campaign_identity
from clearance.policies.base import LoadedController
from clearance.rollout.backend import Backend
from clearance.rollout.limits import check_batch_size, check_workers
from clearance.rollout.regimes import RegimeSplit, allocation_conditions
from clearance.rollout.seeds import check_master_seed
from clearance.safety import SafetySpec
from clearance.stats import PosteriorRule
from clearance.stats.boundary import check_can_approve
from clearance.stats.hierarchical import RegimeRule
from clearance.stats.regime_sequential import ALLOCATIONS, BY_G, LEAST_SETTLED, REGIME_LOOK_EVERY, regime_stopping_rule

ON_ERROR = ("fail", "abort")


@dataclass(kw_only=True)
class RunSettings:
    """What is run (domain, controller, G, spec, master seed), where its evidence is stored
    (``ledger``; None: in memory) and how (workers, batch, backend, stall timeout, the box)."""

    domain: Domain
    controller: LoadedController
    conditions: ConditionDistribution
    spec: SafetySpec
    master_seed: int = 0
    workers: int | None = None
    #: Environments stepped together per worker; None: 32 for a neural network (a numpy forward
    #: pass or a controller in its own process: each step of the batch is one call of it, and
    #: 32 rows a call halve its fixed cost), 16 otherwise. Evidence does not depend on it.
    batch_size: int | None = None
    backend: Backend | None = None  # None: LocalBackend(workers, stall_timeout)
    ledger: str | Path | None = None
    #: How to load the domain again (replay): a built-in name or module:factory.
    domain_ref: str | None = None
    #: Seconds without any finished rollout before the campaign stops as stuck (local workers).
    stall_timeout: float = 600.0
    #: Refuse to run unless user code gets the whole box here (namespaces, Landlock, seccomp).
    require_isolation: bool = False

    def __post_init__(self) -> None:
        self.master_seed = check_master_seed(self.master_seed)
        self.workers = check_workers(self.workers)
        self.batch_size = check_batch_size(self.batch_size)
        if not self.stall_timeout > 0:
            raise InvalidInputError(expected("--stall-timeout > 0 seconds", self.stall_timeout))
        self.spec.check_quantities(self.domain.outcome_quantities)
        if self.domain_ref is None:
            self.domain_ref = self.domain.name
        if self.require_isolation:
            check_isolation(self.backend)

    @property
    def runs_user_code(self) -> bool:
        """Code the gate cannot vouch for runs in this campaign (in the box): the controller's or
        a plug-in domain's."""
        from clearance.rollout.local import user_code_in

        return user_code_in(self.controller.controller, self.domain)

    def isolation_notice(self) -> str | None:
        """One line when this campaign's user code gets less than the whole box here."""
        from clearance._child import box_isolation

        if self.runs_user_code and getattr(self.backend, "name", "local") == "ray":
            if self.require_isolation:
                return None  # every node's box is checked as its chunks return
            return ("user code runs in its box on Ray's nodes (a plug-in domain's in a boxed child of Ray's worker); "
                    "each node's box is checked only with --require-isolation")
        found = box_isolation() if self.runs_user_code else None
        if found is None or found.complete:
            return None
        return f"user code runs in a partial box here ({found.describe()}); --require-isolation refuses that"

    def chosen_batch_size(self) -> int:
        """``batch_size``, or the default for this controller (see the field)."""
        if self.batch_size is not None:
            return self.batch_size
        from clearance.policies.isolation import ControllerRef
        from clearance.policies.loader import numpy_forward

        neural = isinstance(self.controller.controller, ControllerRef) or numpy_forward(self.controller.controller) is not None
        return 32 if neural else 16

    def identity(self, rule_json: dict[str, Any], mode: str) -> dict[str, Any]:
        """What makes two campaigns the same campaign (the columns resume and reuse compare)."""
        return campaign_identity(self.domain_ref, self.controller, self.spec, self.conditions, rule_json, mode,
                                 self.master_seed)


@dataclass(kw_only=True)
class CampaignSettings(RunSettings):
    """A validation campaign: the run, and what decides it."""

    rule: PosteriorRule
    fixed: bool = False
    on_error: str = "fail"
    resume: bool = False
    campaign_id: int | None = None
    #: Pause once this many rollouts are in, undecided (``clearance select`` gives a candidate a
    #: few rollouts at a time); the campaign is then ``paused`` and a resume continues it.
    stop_after: int | None = None
    #: Run even when no outcome can approve under the rule and N_max (a measurement, not a gate):
    #: without it such a campaign is refused before its first rollout.
    allow_no_approval: bool = False
    #: Resume a campaign this user's key cannot authenticate (unkeyed, or keyed with another key):
    #: the study builds on its committed ledgers; the gate never does.
    accept_unkeyed: bool = False
    #: Stop on the regimes of this split of G (``rollout/regimes.py``; a sequential campaign
    #: only): the campaign ends when every regime is settled fit or one unfit (the regime rule
    #: of ``rule``'s p0, τ_A, τ_R, N_min and N_max), and each row records its regime.
    regimes: RegimeSplit | None = None
    #: With ``regimes``: rows drawn from G (``"G"``), or allocated block by block to the regimes
    #: least settled (``"least-settled"``: each row's ζ from its regime's own sub-distribution of G,
    #: a mixture's component or G given the parameter's bin).
    regime_allocation: str = BY_G

    def __post_init__(self) -> None:
        if self.on_error not in ON_ERROR:
            raise InvalidInputError(expected(f"on-error among {list(ON_ERROR)}", self.on_error))
        if self.resume and self.ledger is None:
            raise InvalidInputError(expected("--ledger PATH with --resume", "no ledger"))
        if self.stop_after is not None and (self.fixed or int(self.stop_after) < 1):
            raise InvalidInputError(expected("a pause after ≥ 1 rollouts of a sequential campaign", self.stop_after))
        super().__post_init__()
        if not self.allow_no_approval:
            check_can_approve(self.rule, fixed=self.fixed)
        if self.regimes is not None:
            if self.fixed:
                raise InvalidInputError(expected(
                    "regimes to stop a sequential campaign (a fixed campaign runs N_max rollouts and is judged on "
                    "its regimes after: Verdict.with_regimes)", "a fixed campaign"))
            regime_stopping_rule(self.rule)  # a bayes rule, refused before any rollout otherwise
            self.regimes.check_conditions(self.conditions)
            self.regimes = self.regimes.bound(self.conditions, self.master_seed)
        self._check_allocation()

    def _check_allocation(self) -> None:
        if self.regime_allocation not in ALLOCATIONS:
            raise InvalidInputError(expected(f"a regime allocation among {list(ALLOCATIONS)}", self.regime_allocation))
        if self.regime_allocation == BY_G:
            return
        if self.regimes is None:
            raise InvalidInputError(expected("allocation to the least settled regimes with --regimes", "no regimes"))
        self.task_conditions()  # each regime drawable on its own, refused before any rollout otherwise

    def task_conditions(self) -> ConditionDistribution:
        """What the engine draws ζ from: G, or — rows allocated to regimes — G's view by regime
        (``rollout.regimes.allocation_conditions``; built per block of rows: a bisection per bin
        edge, nothing beside the block's rollouts, and the settings stay plain fields)."""
        if not self.allocates or self.regimes is None:
            return self.conditions
        return allocation_conditions(self.regimes, self.conditions)

    @property
    def mode(self) -> str:
        return "fixed" if self.fixed else "sequential"

    @property
    def allocates(self) -> bool:
        """Rows allocated to the least settled regimes, block by block (not drawn from G)."""
        return self.regimes is not None and self.regime_allocation == LEAST_SETTLED

    def regime_rule(self) -> RegimeRule | None:
        """The rule this campaign stops by when it stops on regimes (None: the pooled ``rule``)."""
        return None if self.regimes is None else regime_stopping_rule(self.rule)

    def rule_json(self, rule: PosteriorRule | None = None) -> dict[str, Any]:
        """The rule as the ledger records it: ``rule.describe()``, and with regimes the split it
        stops on (its text, its number of regimes, the looks' spacing: what an audit recomputes
        the stopping time from)."""
        described = (rule or self.rule).describe()
        if self.regimes is None:
            return described
        regimes = {"split": self.regimes.describe(), "count": len(self.regimes.labels), "look_every": REGIME_LOOK_EVERY}
        return {**described, "regimes": {**regimes, "allocation": LEAST_SETTLED} if self.allocates else regimes}


def check_isolation(backend: Any = None) -> None:
    """Refuse (exit 2) where user code cannot get the whole box: ``--require-isolation``. On Ray the
    box is each node's: the backend checks it as every chunk returns (``rollout/ray_backend.py``)."""
    from clearance._child import box_isolation

    if getattr(backend, "name", "local") == "ray":
        backend.require_isolation = True
        return
    found = box_isolation()
    if not found.complete:
        raise IsolationError(expected("--require-isolation: user code boxed by namespaces, Landlock and seccomp",
                                      found.describe()))


def identity_of(s: CampaignSettings) -> dict[str, Any]:
    """A validation campaign's identity: its rule and mode decide with the rest."""
    return s.identity(s.rule_json(), s.mode)
