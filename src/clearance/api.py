"""The Python API: one call validates a controller and returns a :class:`Verdict`.

>>> import clearance
>>> verdict = clearance.validate("tuned-heuristic", conditions="nominal")  # doctest: +SKIP
>>> verdict.decision, verdict.successes, verdict.trials, verdict.stopping_time  # doctest: +SKIP
('approve', 58, 58, 58)
>>> round(verdict.approval_probability, 4)                                   # doctest: +SKIP
0.9515

A rule under which no outcome can approve is refused before any rollout (``max_rollouts=40``:
even 40 safe of 40 give q = 0.878 < τ_A; the message names N_max = 58, the smallest that can);
``allow_no_approval=True`` runs such a measurement anyway.

``clearance validate --json`` prints ``Verdict.to_dict()`` of the same arguments: the CLI and
this module resolve their inputs in one pipeline (``clearance.runs``) and serialize through
this class.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from clearance._json import SCHEMA_VERSION
from clearance.campaign import CampaignSettings, CampaignSummary, Progress, run_campaign
from clearance.campaign.result import ValidationResult
from clearance.domains import Domain
from clearance.errors import InvalidInputError, expected
from clearance.evidence.records import RolloutResult
from clearance.runs.backend import make_backend
from clearance.runs.inputs import CampaignInputs, resolve_inputs
from clearance.runs.objects import controller_from_object
from clearance.stats import BayesianRule, BetaPrior, BoundaryRule, Posterior, PosteriorRule, capped_min_rollouts

if TYPE_CHECKING:
    from clearance.runs.judgement import Judgement
    from clearance.runs.real import RealVerdict
    from clearance.runs.regimes import RegimeBins, RegimeComponents, RegimeVerdict
    from clearance.runs.selection import SelectionResult
    from clearance.search.estimate import EstimateResult
    from clearance.search.falsify import FalsifyResult
    from clearance.search.runner import SearchSettings
    from clearance.search.sensitivity import SensitivityResult

#: Keys of the JSON verdict left out unless asked for (they grow with the campaign).
PER_ROLLOUT_KEYS = ("trajectory", "seeds")


@dataclass(frozen=True)
class Verdict:
    """The outcome of a validation campaign.

    Attributes:
        decision: ``"approve"``, ``"reject"`` or ``"continue"`` (undecided at N_max: ``inconclusive``).
        successes, trials: S and n of the evidence the decision used.
        approval_probability: q_n = P(p ≥ p0 | evidence) (eq:approval_probability).
        false_approval_risk: 1 − q_n.
        posterior: the Beta posterior of the capability p.
        stopping_time: N_π, the rollout at which the rule stopped (N_max if it never did).
        trajectory: q_n for n = 1 … N_π, as ``{"n", "successes", "approval_probability"}`` rows.
        constraint_pass_rates: per safety constraint, the fraction of rollouts it held in.
        rollouts: every rollout computed, in index order (also those after N_π).
    """

    decision: str
    successes: int
    trials: int
    approval_probability: float
    false_approval_risk: float
    posterior: Posterior
    stopping_time: int | None
    inconclusive: bool
    trajectory: list[dict[str, Any]]
    constraint_pass_rates: dict[str, float | None]
    rollouts: list[RolloutResult] = field(repr=False)
    #: Everything the campaign found and how it ran (``campaign/result.py``): what ``to_dict`` prints.
    result: ValidationResult | None = field(repr=False, default=None)
    #: With real outcomes: the decision on the real system's capability (``runs/real.py``).
    real: RealVerdict | None = None
    #: With regimes: the decision that the controller is fit in every regime (``runs/regimes.py``).
    regimes: RegimeVerdict | None = None

    @property
    def deployment_decision(self) -> str:
        """The decision to act on: the real system's when real outcomes were given, every regime's
        when regimes were, else the campaign's."""
        if self.real is not None:
            return self.real.decision
        return self.regimes.decision if self.regimes is not None else self.decision

    def with_regimes(self, regimes: str | RegimeBins | RegimeComponents) -> Verdict:
        """This verdict with its rows judged regime by regime (``PARAM:EDGES``, or the components
        of a mixture G bound to its campaign): approve only when every regime is fit
        (``stats/hierarchical.py``)."""
        from dataclasses import replace

        from clearance.runs.regimes import parse_regimes, regime_verdict
        from clearance.stats.rules import rule_from_description

        bins = parse_regimes(regimes) if isinstance(regimes, str) else regimes
        rule = rule_from_description(self._result().rule)
        bins = bins.bound(master_seed=self._result().master_seed)
        return replace(self, regimes=regime_verdict(self.rollouts, self.trials, rule, bins))

    def with_real(self, real: Any, discount_prior: tuple[float, float] = (1.0, 1.0)) -> Verdict:
        """This verdict with real outcomes (a file of field outcomes or booleans) judged with its
        simulated evidence on p_real (``stats/sim_to_real.py``)."""
        from dataclasses import replace

        from clearance.runs.real import read_real_outcomes, real_verdict
        from clearance.stats.rules import rule_from_description

        rule = rule_from_description(self._result().rule)
        got = real_verdict(self.successes, self.trials, rule, read_real_outcomes(real), discount_prior)
        return replace(self, real=got)

    def judged(self, judgement: Judgement) -> Verdict:
        """This verdict judged by real outcomes or regimes as well, when ``judgement`` holds either."""
        if judgement.real is not None:
            return self.with_real(judgement.real, judgement.discount_prior)
        if judgement.regimes is not None:
            return self.with_regimes(judgement.regimes)
        return self

    @classmethod
    def from_summary(cls, summary: CampaignSummary, rule: PosteriorRule) -> Verdict:
        r = summary.result
        return cls(decision=r.decision, successes=r.successes, trials=r.trials,
                   approval_probability=r.approval_probability, false_approval_risk=r.false_approval_risk,
                   posterior=rule.prior.update(r.successes, r.trials), stopping_time=r.stopping_time,
                   inconclusive=r.inconclusive, trajectory=[t.to_json() for t in r.trajectory],
                   constraint_pass_rates=dict(r.constraint_pass_rates), rollouts=list(summary.results), result=r)

    def _result(self) -> ValidationResult:
        if self.result is None:
            raise InvalidInputError(expected("a verdict of a campaign (Verdict.from_summary)", "one built by hand"))
        return self.result

    @property
    def approved(self) -> bool:
        return self.decision == "approve"

    def to_dict(self, *, trajectory: bool = False) -> dict[str, Any]:
        """The JSON object ``clearance validate --json`` prints (``--trajectory``: with q_n per n and the seeds)."""
        kept = {k: v for k, v in self._result().to_json().items() if trajectory or k not in PER_ROLLOUT_KEYS}
        if self.real is not None:
            kept["real"] = self.real.to_json()
        if self.regimes is not None:
            kept["regimes"] = self.regimes.to_json()
        return {"schema_version": SCHEMA_VERSION, "command": "validate", **kept}


def rule_for(rule: str | Path | PosteriorRule | None, min_rollouts: int | None, max_rollouts: int | None
             ) -> PosteriorRule:
    """The campaign rule of :func:`validate`'s ``rule``, ``min_rollouts`` and ``max_rollouts``."""
    given: Any = rule
    if isinstance(rule, (str, Path)):
        from clearance.rulefile import load_rule_file

        given = load_rule_file(rule)[0]
    if given is not None and not isinstance(given, PosteriorRule):
        raise InvalidInputError(expected("a BayesianRule or BoundaryRule (or their rule file) for a validation "
                                         "campaign", type(given).__name__))
    base = given or BayesianRule()
    if min_rollouts is None and max_rollouts is None:
        return base
    if isinstance(base, BoundaryRule):  # its rows are the design: N_min and N_max come with them
        raise InvalidInputError(expected("no min_rollouts / max_rollouts with a boundary table (its rows set both)",
                                         {"min_rollouts": min_rollouts, "max_rollouts": max_rollouts}))
    if not isinstance(base, BayesianRule):  # pragma: no cover - PosteriorRule has these two kinds
        raise InvalidInputError(expected("a bayes rule", base.name))
    return BayesianRule(p0=base.p0, tau_accept=base.tau_accept, tau_reject=base.tau_reject,
                        prior=BetaPrior(base.prior.alpha, base.prior.beta),
                        min_rollouts=capped_min_rollouts(min_rollouts, base.min_rollouts, max_rollouts),
                        max_rollouts=base.max_rollouts if max_rollouts is None else max_rollouts)


def _inputs(controller: Any, domain: str | Domain | None, conditions: Any, spec: Any, trust_model_code: bool,
            vecnormalize: Any) -> CampaignInputs:
    return resolve_inputs(controller, domain=domain, conditions=conditions, spec=spec,
                          trust_model_code=trust_model_code, vecnormalize=vecnormalize, notes=_remark)


def _remark(line: str) -> None:
    """What the CLI says on stderr before a campaign (a constraint that cannot decide, the
    discrete twin chosen), said to a Python caller as a warning."""
    import warnings

    warnings.warn(line, UserWarning, stacklevel=4)


def settings(controller: Any, *, domain: str | Domain | None = None, conditions: Any = None,
             spec: Any = None, rule: Any = None, seed: int = 0, fixed: bool = False,
             max_rollouts: int | None = None, min_rollouts: int | None = None, ledger: str | Path | None = None,
             resume: bool = False, workers: int | None = None, backend: Any = "local", batch_size: int | None = None,
             on_error: str = "fail", campaign_id: int | None = None, stall_timeout: float = 600.0,
             trust_model_code: bool = False, vecnormalize: Any = None, allow_no_approval: bool = False,
             require_isolation: bool = False, regimes: Any = None, regime_allocation: str = "G") -> CampaignSettings:
    """The campaign :func:`validate` runs; ``clearance validate`` builds the same one (``runs.inputs``).
    With ``regimes`` (``"PARAM:EDGES"``, ``"scenarios"`` or a split; sequential only) it stops on them."""
    chosen_rule = rule_for(rule, min_rollouts, max_rollouts)
    if isinstance(regimes, str):
        from clearance.rollout.regimes import parse_regimes

        regimes = parse_regimes(regimes)
    got = _inputs(controller, domain, conditions, spec, trust_model_code, vecnormalize)
    return got.settings(CampaignSettings, rule=chosen_rule, master_seed=seed, fixed=fixed, workers=workers,
                        batch_size=batch_size, on_error=on_error, ledger=ledger, resume=resume, campaign_id=campaign_id,
                        backend=make_backend(backend, workers, stall_timeout), stall_timeout=stall_timeout,
                        allow_no_approval=allow_no_approval, require_isolation=require_isolation, regimes=regimes,
                        regime_allocation=regime_allocation)


def _stderr_progress() -> Callable[[Progress], None]:
    import sys

    def show(p: Progress) -> None:
        q = f"{p.approval_probability:.4f}" if p.n else "—"
        print(f"\rn {p.n}/{p.max_rollouts}  S {p.successes}  F {p.failures}  q {q}  {p.decision}",
              end="", file=sys.stderr, flush=True)

    return show


def validate(controller: Any, *, domain: str | Domain | None = None, conditions: Any = None,
             spec: Any = None, rule: Any = None, seed: int = 0, fixed: bool = False,
             max_rollouts: int | None = None, min_rollouts: int | None = None, ledger: str | Path | None = None,
             resume: bool = False, workers: int | None = None, backend: Any = "local",
             progress: bool | Callable[[Progress], None] = False, **options: Any) -> Verdict:
    """Validate ``controller`` by rollouts under ``conditions`` and decide (sec:sequential).

    Args:
        controller: a specification as on the CLI (``"models/ppo-7M"``, ``"sb3:run.zip"``, an
            RL Zoo folder, ``"onnx:policy.onnx"``, ``"pkg.mod:factory"``, a built-in name), a
            Controller object, a function ``f(observations) -> actions``, or any object with
            ``predict(obs, deterministic=True)`` (an SB3 model in memory is exported to the numpy
            format on the fly and hashed from its weights).
        domain: a domain name, ``module:factory``, or a Domain object (None: the environment an RL
            Zoo run was trained on, else the lander — its discrete twin for discrete actions — as on the CLI).
        conditions: a preset name, a TOML file, or a ConditionDistribution (None: the domain's default).
        spec: None (the domain's default safety spec), a TOML file, or a SafetySpec.
        rule: None (the paper's rule), a BayesianRule, a BoundaryRule, or a rule file from ``clearance design``.
        seed: the campaign's master seed; rollout i draws from SeedSequence(seed, spawn_key=(i,)).
        fixed: run all N_max rollouts and decide once (else stop at the sequential stopping time).
        max_rollouts: override the rule's N_max.
        min_rollouts: override the rule's N_min.
        ledger: an SQLite evidence ledger to write (None: in memory only).
        resume: continue the ledger's last campaign of this controller and settings.
        workers: worker processes (default: all cores).
        backend: ``"local"``, ``"ray"``, or a backend object with ``run(task, indices, should_stop)``.
        progress: True for a progress line on stderr, or a callable receiving each Progress.
        **options: ``batch_size``, ``on_error``, ``campaign_id``, ``stall_timeout``,
            ``trust_model_code``, ``vecnormalize``, ``allow_no_approval``, ``require_isolation`` (as the CLI options of those
            names: a rule under which no outcome approves is refused unless ``allow_no_approval``; for an in-memory
            SB3 model also a ``VecNormalize``, and by default the model's own ``get_vec_normalize_env()``);
            ``real_outcomes`` (a file of field outcomes or a list of booleans: the verdict's ``real`` is then the
            decision on the real system's capability, ``deployment_decision``) and ``sim_discount_prior``
            (the Beta prior (c, d) on the simulator's discount; default uniform); ``regimes``
            (``"PARAM:EDGES"`` or ``"scenarios"``: the verdict's ``regimes`` approves only when every bin of
            that condition parameter, or every component of a mixture G, is fit, ``deployment_decision``;
            a sequential campaign stops on them) and ``regime_allocation`` (``"least-settled"``: rows allocated every
            10 rollouts to the regimes least settled, each drawn from its own regime: its component, or G given
            the parameter's bin).

    Returns:
        The :class:`Verdict`.

    Raises:
        ControllerLoadError, ConfigError, InvalidInputError: bad input (the CLI's exit 2).
        LedgerError: a ledger that cannot be written or resumed.
        RuntimeFailure: workers that died or stalled (the CLI's exit 4; resume continues).
    """
    from clearance.runs.judgement import Judgement

    judgement = Judgement.of(rule_for(rule, min_rollouts, max_rollouts), real_outcomes=options.pop("real_outcomes", None),
                             discount_prior=options.pop("sim_discount_prior", (1.0, 1.0)),
                             regimes=options.pop("regimes", None))  # refused before anything is probed
    s = settings(controller, domain=domain, conditions=conditions, spec=spec, rule=rule, seed=seed, fixed=fixed,
                 max_rollouts=max_rollouts, min_rollouts=min_rollouts, ledger=ledger, resume=resume,
                 workers=workers, backend=backend, regimes=None if fixed else judgement.regimes, **options)
    judgement = judgement.bound(s.conditions)
    callback = _stderr_progress() if progress is True else (progress or None)
    summary = run_campaign(s, callback)
    if progress is True:
        import sys

        print(file=sys.stderr)
    return Verdict.from_summary(summary, s.rule).judged(judgement)


def search_settings(controller: Any, *, domain: str | Domain | None = None, conditions: Any = None,
                    spec: Any = None, seed: int = 0, ledger: str | Path | None = None, workers: int | None = None,
                    backend: Any = "local", batch_size: int | None = None, stall_timeout: float = 600.0,
                    trust_model_code: bool = False, vecnormalize: Any = None,
                    require_isolation: bool = False) -> SearchSettings:
    """The settings :func:`falsify`, :func:`estimate` and :func:`sensitivity` run (as :func:`settings`,
    without a rule: a search decides nothing)."""
    from clearance.search.runner import SearchSettings

    got = _inputs(controller, domain, conditions, spec, trust_model_code, vecnormalize)
    return got.settings(SearchSettings, master_seed=seed, workers=workers, batch_size=batch_size,
                        backend=make_backend(backend, workers, stall_timeout), ledger=ledger, stall_timeout=stall_timeout,
                        require_isolation=require_isolation)


def falsify(controller: Any, *, budget: int = 1000, method: str = "thompson", move_nuisance: bool = False,
            **options: Any) -> FalsifyResult:
    """Search G's support for conditions under which ``controller`` violates the spec.

    ``options`` are :func:`search_settings`'s. The result has the failures found, their modes
    (each with its most likely member under G), the progress and a stress distribution
    (``result.stress``, a ConditionDistribution to :func:`validate` under). ``move_nuisance``:
    the per-step nuisance is searched too (a domain that can move it: the lander's dispersion).
    The rollouts are a search campaign: never approval evidence."""
    from clearance.search.falsify import falsify as run

    return run(search_settings(controller, **options), method=method, budget=budget, move_nuisance=move_nuisance)


def estimate(controller: Any, *, target_rse: float = 0.2, budget: int = 20000, method: str = "is-ce",
             rerun_failures: int = 0, **options: Any) -> EstimateResult:
    """P_G(fail) by importance sampling over the conditions (``is-ce``), over the per-step nuisance
    (``sis-ce``: sequential, on a domain that can move it) or plain sampling (``mc``) to a relative
    standard error; ``result.estimate`` holds the number (None when its diagnostics fail) and
    ``result.note()`` says when importance sampling did not help. ``rerun_failures = K``: each
    failure used re-run K times with fresh nuisance, and ``result.proposal_gain`` says what any
    proposal over the conditions could gain (``stats/proposal_gain.py``)."""
    from clearance.search.estimate import estimate as run

    return run(search_settings(controller, **options), method=method, target_rse=target_rse, budget=budget,
               rerun_failures=rerun_failures)


def sensitivity(controller: Any, *, base_samples: int = 256, **options: Any) -> SensitivityResult:
    """Sobol' first and total indices of the safety margin and the failure indicator for every
    parameter of G and for the nuisance (a Saltelli design of ``base_samples × (d + 3)`` rollouts)."""
    from clearance.search.sensitivity import sensitivity as run

    return run(search_settings(controller, **options), base_samples=base_samples)


def select(candidates: Sequence[Any], *, domain: str | Domain | None = None, conditions: Any = None,
           spec: Any = None, alpha: float = 0.05, p0: float = 0.95, p1: float = 0.99, power: float = 0.8,
           max_rollouts: int = 1000, rule: str | Path | PosteriorRule | None = None, goal: str = "first",
           best_threshold: float = 0.9, budget: int | None = None, batch: int = 10,
           ledger: str | Path | None = None, seed: int = 0, independent_seeds: bool = False,
           workers: int | None = None, backend: Any = "local", trust_model_code: bool = False,
           log: Callable[[str], None] | None = None) -> SelectionResult:
    """Which of ``candidates`` to deploy, with P(approve any candidate with p < p0) ≤ ``alpha``.

    ``candidates``: controller sources (as :func:`validate` takes them), a zoo (its
    ``manifest.json`` or folder), a folder of checkpoints, a glob, or loaded controllers. Each
    candidate is judged by one rule designed for α/k (the optimal boundary table; ``rule`` to give
    another, whose k × false-approval rate must be ≤ α), sequentially, the next rollouts going
    to the candidate whose decision is nearest (``goal="first"``: stop at the first approval;
    ``"best"``: until the approved one is the best with probability ≥ ``best_threshold``). The same
    as ``clearance select``."""
    from clearance.runs.select import selection_settings
    from clearance.runs.selection import run_selection

    chosen = None if rule is None else rule if isinstance(rule, PosteriorRule) else rule_for(rule, None, None)
    settings = selection_settings(
        candidates, domain=domain, conditions=conditions, spec=spec, trust_model_code=trust_model_code, alpha=alpha,
        p0=p0, p1=p1, power=power, horizon=max_rollouts, rule=chosen, goal=goal, best_threshold=best_threshold,
        budget=budget, batch=batch, ledger=ledger, master_seed=seed, independent_seeds=independent_seeds,
        workers=workers, backend=make_backend(backend, workers, 600.0))
    return run_selection(settings, log=log or (lambda line: None))


__all__: Sequence[str] = ["Verdict", "validate", "settings", "controller_from_object", "falsify", "estimate",
                          "select",
                          "sensitivity", "search_settings"]
