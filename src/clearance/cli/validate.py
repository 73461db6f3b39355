"""``clearance validate``: one campaign, its progress and its verdict."""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from clearance._format import escape_terminal
from clearance.cli.common import (
    DECISION_EXIT,
    add_json_option,
    add_quiet_option,
    add_rule_options,
    batch_size_arg,
    check_new_output,
    console,
    console_err,
    decision_style,
    emit,
    escape,
    float_arg,
    fmt_prob,
    int_arg,
    positive_float,
    posterior_rule_from_args,
    versioned,
    workers_arg,
    write_json_atomically,
)
from clearance.cli.summary import append_summary_markdown, check_summary_target
from clearance.cli.zoo_run import add_zoo_options, resolve_zoo_options
from clearance.errors import InvalidInputError, expected
from clearance.policies.isolation import CALL_TIMEOUT, MEMORY_LIMIT

if TYPE_CHECKING:
    from clearance.api import Verdict
    from clearance.campaign import CampaignSettings, CampaignSummary
    from clearance.campaign import Progress as CampaignProgress
    from clearance.campaign.result import ValidationResult
    from clearance.runs.inputs import CampaignInputs
    from clearance.runs.real import RealVerdict
    from clearance.runs.regimes import RegimeVerdict
    from clearance.stats import BayesianRule, PosteriorRule


def load_campaign_inputs(args: argparse.Namespace) -> CampaignInputs:
    """The options' values through the one pipeline the API uses (``runs.inputs``)."""
    from clearance.runs.inputs import resolve_inputs

    quiet = getattr(args, "verbosity", 0) < 0
    got = resolve_inputs(args.controller, domain=args.domain, conditions=args.conditions, spec=args.spec,
                         trust_model_code=args.trust_model_code, vecnormalize=getattr(args, "vecnormalize", None),
                         call_timeout=args.controller_timeout, memory_limit=int(args.controller_memory * 2**30),
                         notes=None if quiet else _note)
    args.domain = got.domain_ref
    return got


def _note(line: str) -> None:
    print(f"clearance: {escape_terminal(line)}", file=sys.stderr)


def _describe_inputs(settings: Any) -> None:
    """``-v``: what is about to run, on stderr (the controller's identity and how it was loaded)."""
    c = settings.controller
    extra = "".join(f", {k} {v}" for k, v in c.options.items())
    print(f"clearance: controller {c.name} ({c.kind}, sha256 {c.sha256}{extra}) from {c.source}", file=sys.stderr)
    print(f"clearance: {settings.domain_ref} under {settings.conditions.name}, spec {settings.spec.name}, rule "
          f"{settings.rule.describe()}, seed {settings.master_seed}, {settings.mode}, ledger {settings.ledger or 'in memory'}",
          file=sys.stderr)


def check_ledger_target(args: argparse.Namespace) -> None:
    if args.ledger is None:
        return
    path = Path(args.ledger)
    if path.exists() and path.is_dir():
        raise InvalidInputError(expected("a ledger file path", f"{path} (a directory)"))
    if not path.exists():
        if getattr(args, "resume", False):
            raise InvalidInputError(expected("an existing ledger to resume", str(path)))
        if not path.parent.exists():
            raise InvalidInputError(expected("a ledger path in an existing directory", str(path)))
        import os

        if not os.access(path.parent, os.W_OK):
            raise InvalidInputError(expected("a writable ledger directory", str(path.parent)))


def cmd_validate(args: argparse.Namespace) -> int:
    from clearance.api import Verdict
    from clearance.campaign import CampaignSettings
    from clearance.runs.judgement import Judgement

    resolve_zoo_options(args)
    if args.campaign is not None and not args.resume:
        raise InvalidInputError(expected("--campaign only with --resume", f"--campaign {args.campaign}"))
    if args.json_out:
        check_new_output(Path(args.json_out), args.force, "--json-out file")
        if args.ledger and Path(args.json_out).resolve() == Path(args.ledger).resolve():
            raise InvalidInputError(expected("a --json-out path other than the ledger", args.json_out))
    rule = posterior_rule_from_args(args)
    calibration = None
    if args.calibrate_alpha is not None:
        rule, calibration = calibrate(rule, args.calibrate_alpha)
    check_ledger_target(args)
    if args.summary_md:
        check_summary_target(Path(args.summary_md))
    judgement = Judgement.of(rule, real_outcomes=args.real_outcomes, discount_prior=tuple(args.sim_discount_prior),
                             regimes=args.regimes)  # refused before anything is probed
    got = load_campaign_inputs(args)
    settings = got.settings(
        CampaignSettings, rule=rule, master_seed=args.seed, fixed=args.fixed, workers=args.workers,
        batch_size=args.batch_size, on_error=args.on_error, ledger=args.ledger, resume=args.resume,
        campaign_id=args.campaign, backend=make_backend(args), stall_timeout=args.stall_timeout,
        allow_no_approval=args.allow_no_approval, require_isolation=args.require_isolation,
        regimes=None if args.fixed else judgement.regimes,  # a sequential campaign stops on its regimes
        regime_allocation=args.allocate,
    )
    judgement = judgement.bound(got.conditions)
    if args.verbosity > 0:
        _describe_inputs(settings)
    notice = settings.isolation_notice()
    if notice and args.verbosity >= 0:
        print(f"clearance: {notice}", file=sys.stderr)
    summary = run_with_progress(settings, quiet=args.verbosity < 0, label=got.controller.name)
    if calibration is not None:
        summary = replace(summary, result=replace(summary.result, calibration=calibration))
    verdict = Verdict.from_summary(summary, rule).judged(judgement)
    payload = verdict.to_dict(trajectory=args.trajectory)
    if args.json_out:
        write_json_atomically(Path(args.json_out), versioned(args, payload))
    if args.summary_md:
        append_summary_markdown(Path(args.summary_md), verdict)
    emit(args, payload, lambda: print_validation(verdict))
    return DECISION_EXIT[verdict.deployment_decision]


def calibrate(rule: PosteriorRule, alpha: float) -> tuple[BayesianRule, dict[str, Any]]:
    """``--calibrate-alpha``: the smallest τ_A whose exact false-approval rate is ≤ alpha."""
    from clearance.stats import BayesianRule, false_approval_rate
    from clearance.stats.design import calibrate_tau_accept

    if not isinstance(rule, BayesianRule):
        raise InvalidInputError(expected("--calibrate-alpha with a bayes rule (a boundary table keeps the α it was "
                                         "designed for)", f"a {rule.name} rule file"))
    calibrated = calibrate_tau_accept(rule, alpha)
    return calibrated, {"alpha": alpha, "given_tau_accept": rule.tau_accept,
                        "given_false_approval_rate": false_approval_rate(rule),
                        "tau_accept": calibrated.tau_accept,
                        "false_approval_rate": false_approval_rate(calibrated)}


def add_backend_options(p: argparse.ArgumentParser) -> None:
    """``--backend`` and ``--address``, read by ``make_backend``."""
    p.add_argument("--backend", choices=["local", "ray"], default="local",
                   help="local worker processes (default) or Ray tasks (the ray extra)")
    p.add_argument("--address", help="Ray to use: local (a private instance), auto (the cluster `ray start` recorded) "
                                     "or HOST:PORT; default RAY_ADDRESS, else local")


def make_backend(args: argparse.Namespace) -> Any:
    """``--backend local`` (default: worker processes here) or ``--backend ray [--address …]``."""
    from clearance.runs.backend import make_backend as build

    return build(getattr(args, "backend", "local"), args.workers, getattr(args, "stall_timeout", None),
                 getattr(args, "address", None))


def run_with_progress(settings: CampaignSettings, *, quiet: bool, label: str) -> CampaignSummary:
    """Run the campaign with a progress bar on a terminal, a progress line otherwise (``quiet``: none)."""
    from clearance.campaign import run_campaign

    if quiet:
        return run_campaign(settings)
    if not sys.stderr.isatty():
        from clearance.cli.progress import ProgressLine

        line = ProgressLine()
        summary = run_campaign(settings, progress=line)
        line.finish()
        return summary
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    columns = [TextColumn(f"[bold]{label}[/]"), BarColumn(), MofNCompleteColumn(),
               TextColumn("{task.fields[info]}"), TimeElapsedColumn()]
    with Progress(*columns, console=console_err(), transient=False) as bar:
        task = bar.add_task("validate", total=settings.rule.max_rollouts, info="")

        def update(p: CampaignProgress) -> None:
            q = "—" if p.n == 0 else fmt_prob(p.approval_probability)
            bar.update(task, completed=p.n,
                       info=f"S={p.successes} F={p.failures} q={q} {p.decision} (computed {p.computed})")

        return run_campaign(settings, progress=update)


def headline(r: ValidationResult) -> str:
    """What was asked, in the verdict's first line: the controller on which domain, under which
    conditions, judged by which spec — and the rule when it is not the paper's (the same model
    can be approved on one domain and rejected on another; the headline must say which)."""
    from clearance.stats import BayesianRule
    from clearance.stats.rules import rule_from_description

    rule = rule_from_description(r.rule)
    paper = BayesianRule(min_rollouts=rule.min_rollouts, max_rollouts=rule.max_rollouts)
    text = f"{r.controller['name']} on {r.domain} under {r.conditions}, spec {r.spec}"
    if rule != paper:
        text += f", rule p0 = {rule.p0:g}, {rule.thresholds_text()}"  # type: ignore[attr-defined]
    return text


def print_validation(verdict: Verdict) -> None:
    from rich.table import Table

    from clearance.stats.rules import rule_from_description

    c, r = console(), verdict.result
    if r is None:
        raise InvalidInputError(expected("the verdict of a campaign", "one without its result"))
    mode = "fixed-N" if r.mode == "fixed" else "sequential"
    if r.stopped_on_regimes is not None:
        mode += f" on the regimes of {r.stopped_on_regimes}"
        if r.regime_allocation == "least-settled":
            mode += ", rows allocated to the least settled"
    label = "INCONCLUSIVE (continue)" if r.inconclusive else r.decision.upper()
    c.print(f"[{decision_style(r.decision)}]{label}[/]  {escape(headline(r))} ({mode}, N_π = {r.stopping_time}, "
            f"seed {r.master_seed})")
    if r.inconclusive:
        c.print(f"N_max = {r.rule['max_rollouts']} was reached without a decision: the evidence neither approves "
                "nor rejects; more rollouts or a designed rule (clearance design) can settle it.")
    t = Table(show_header=False, box=None)
    t.add_row("evidence", f"n = {r.trials}, S = {r.successes}, F = {r.failures}, "
                          f"prior Beta({r.rule['prior_alpha']:g}, {r.rule['prior_beta']:g})")
    t.add_row("empirical success p̂", f"{r.empirical_success_rate:.3f} → empirical rule: {r.empirical_decision}")
    pooled = " (pooled rows: not G's draws)" if r.regime_allocation == "least-settled" else ""
    t.add_row(f"approval probability q = P(p ≥ {r.p0:g}){pooled}", fmt_prob(r.approval_probability, r.false_approval_risk))
    t.add_row("false-approval risk 1 − q", fmt_prob(r.false_approval_risk, r.approval_probability))
    lo, hi = r.credible_interval
    t.add_row("95 % credible interval", f"[{lo:.3f}, {hi:.3f}]")
    rule = rule_from_description(r.rule)
    t.add_row("thresholds", rule.thresholds_text())  # type: ignore[attr-defined]
    if rule.name == "boundary":
        t.add_row("decided by", "the boundary table (F ≤ a(n) approves, F ≥ r(n) rejects); "
                                "q is the posterior's summary of the evidence, not a threshold here")
    if r.calibration is not None:
        cal = r.calibration
        t.add_row("calibrated τ_A", f"{cal['tau_accept']:.6g} (false-approval rate {fmt_prob(cal['false_approval_rate'])}"
                                    f" ≤ {cal['alpha']:g}); given τ_A {cal['given_tau_accept']:g} had "
                                    f"{fmt_prob(cal['given_false_approval_rate'])}")
    if r.sequential_decision is not None:
        t.add_row("sequential rule on the same outcomes", f"{r.sequential_decision} at n = {r.sequential_stopping_time}")
    t.add_row("pass rate per constraint", ", ".join(f"{k} {v:.2f}" for k, v in r.constraint_pass_rates.items()))
    t.add_row("end reasons", ", ".join(f"{k} {v}" for k, v in r.end_reasons.items()))
    if r.errored_rollouts:
        t.add_row("[red]errored rollouts[/]", str(r.errored_rollouts))
    t.add_row("mean reward", f"{r.mean_reward:.1f}")
    t.add_row("rollouts computed", f"{r.rollouts_computed} ({r.steps} steps in {r.wall_seconds:.1f} s)")
    t.add_row("ledger", f"{r.ledger or '(not kept: no --ledger)'} campaign {r.campaign_id}")
    c.print(t)
    if verdict.real is not None:
        print_real(verdict.real, r.p0)
    if verdict.regimes is not None:
        print_regimes(verdict.regimes, r.p0)


def print_regimes(r: RegimeVerdict, p0: float) -> None:
    """The decision that every regime is fit (``--regimes``): the one the exit code gives."""
    from rich.table import Table

    c = console()
    c.print(f"[{decision_style(r.decision)}]REGIMES {r.decision.upper()}[/]  P(p ≥ {p0:g} in every regime of "
            f"{escape(r.parameter)}) = {fmt_prob(r.all_fit)}; the regime that blocks approval: "
            f"{escape(r.blocking)} (the exit code is this decision's)")
    t = Table(show_header=True, box=None)
    for col in ("regime", "S / n", f"P(p_k ≥ {p0:g})", "posterior mean (pooled)"):
        t.add_column(col)
    for label, s, n, fit, mean in zip(r.labels, r.successes, r.trials, r.fit, r.mean):
        t.add_row(escape(label), f"{s} / {n}", fmt_prob(fit), f"{mean:.4f}")
    c.print(t)
    used, worth = sum(r.trials), r.effective_rollouts
    if used and r.homogeneity_p < 0.05 and worth < used:
        c.print(f"Overdispersion (χ² test of homogeneity p = {fmt_prob(r.homogeneity_p)}): the regimes differ, so "
                f"as a sample of regimes beyond these (a scenario library's population) the {used} rollouts are worth "
                f"{worth:.0f} i.i.d. ones (design effect {used / max(worth, 1e-9):.2f}); P(μ ≥ {p0:g}) = "
                f"{fmt_prob(r.population_fit)} for the population's mean capability μ.")


def print_real(r: RealVerdict, p0: float) -> None:
    """The decision on the real system (``--real-outcomes``): the one the exit code gives."""
    from rich.table import Table

    c = console()
    c.print(f"[{decision_style(r.decision)}]REAL {r.decision.upper()}[/]  on the real system's capability, from "
            f"{r.real_trials} real trials and the simulated evidence (the exit code is this decision's)")
    t = Table(show_header=False, box=None)
    t.add_row("real evidence", f"n = {r.real_trials}, S = {r.real_successes}")
    t.add_row(f"q_real = P(p_real ≥ {p0:g})", fmt_prob(r.approval_probability, r.false_approval_risk))
    t.add_row("simulator discount a", f"E\\[a | data] = {r.discount_mean:.3f} (prior Beta({r.discount_prior[0]:g}, "
                                       f"{r.discount_prior[1]:g})): the simulation counts as "
                                       f"{r.effective_sim_trials:.1f} real trials")
    t.add_row("posterior mean of p_real", f"{r.posterior_mean:.4f}")
    c.print(t)


#: The most address space (GiB) a controller process may be given: 64 TiB, above any machine's memory
#: and below the 47-bit user address space (1e30 GiB was an overflow, exit 4, not a limit).
MAX_CONTROLLER_GIB = 65536.0


def discount_prior_arg(text: str) -> tuple[float, float]:
    parts = text.split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(expected("C,D: two numbers > 0", text))
    from clearance.stats.sim_to_real import check_discount_prior

    try:
        return check_discount_prior(tuple(float_arg(part.strip()) for part in parts))  # type: ignore[arg-type]
    except InvalidInputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def memory_gib(text: str) -> float:
    value = positive_float(text)
    if value > MAX_CONTROLLER_GIB:
        raise argparse.ArgumentTypeError(expected(f"a number of GiB in (0, {MAX_CONTROLLER_GIB:g}]", text))
    return value


def add_input_options(p: argparse.ArgumentParser) -> None:
    """What a campaign runs: controller, domain, conditions, spec and how user code is held
    (read by ``load_campaign_inputs``; ``validate``, ``falsify``, ``estimate``, ``sensitivity``)."""
    p.add_argument("--controller",
                   help="built-in name (tuned-heuristic, heuristic, random), exported policy dir, RL Zoo run folder, "
                        "sb3:PATH.zip, onnx:PATH.onnx or module:callable (or --algo/--env/-f, below)")
    p.add_argument("--domain", help="domain name or module:factory (default lunar-lander, or lunar-lander-discrete "
                                    "for a discrete-action controller)")
    p.add_argument("--conditions", help="a preset of the domain or FILE.toml (default: the domain's own; "
                                        "paper for lunar-lander: nominal | paper | stress)")
    p.add_argument("--spec", help="safety spec TOML (default: the paper's six touchdown constraints)")
    p.add_argument("--trust-model-code", action="store_true",
                   help="load SB3 zips with SB3's own loader (unpickles and runs code in the file)")
    p.add_argument("--controller-timeout", type=positive_float, default=CALL_TIMEOUT, metavar="SECONDS",
                   help="a controller in its own process (module:callable, ONNX, --trust-model-code) that takes "
                        f"longer over one batched call is killed; its rollouts end in error (default {CALL_TIMEOUT:g})")
    p.add_argument("--controller-memory", type=memory_gib, default=MEMORY_LIMIT / 2**30, metavar="GIB",
                   help="address space such a controller process may add; an allocation beyond it is the "
                        f"controller's error (default {MEMORY_LIMIT / 2**30:g})")
    p.add_argument("--vecnormalize", metavar="FILE",
                   help="SB3 VecNormalize statistics of an sb3: zip (default: found where RL Zoo puts them)")
    p.add_argument("--require-isolation", action="store_true",
                   help="refuse to run (exit 2) unless user code gets the whole box here: user and mount "
                        "namespaces, Landlock and seccomp (the campaign records the box it ran in either way)")
    add_zoo_options(p)


def register(sub: argparse._SubParsersAction) -> None:
    """Add this family's commands (each parser beside its handler, above)."""
    p = sub.add_parser("validate", help="validate a controller by rollouts and decide")
    add_input_options(p)
    add_rule_options(p)
    p.add_argument("--json-out", metavar="FILE", help="also write the --json object to FILE (atomically)")
    p.add_argument("--force", action="store_true", help="let --json-out replace an existing file (never a ledger)")
    p.add_argument("--calibrate-alpha", type=float_arg, metavar="ALPHA",
                   help="replace τ_A by the smallest value whose exact false-approval rate is ≤ ALPHA")
    p.add_argument("--fixed", action="store_true", help="run all N_max rollouts; decide once at N_max")
    p.add_argument("--allow-no-approval", action="store_true",
                   help="run even when no outcome can approve under the rule and N_max (a measurement, not a "
                        "gate); without it such a rule is refused before any rollout, naming the N_max that can")
    p.add_argument("--workers", type=workers_arg, default=None, help="worker processes (default: all cores)")
    p.add_argument("--batch-size", type=batch_size_arg, default=None,
                   help="environments stepped together per worker (default 32 for a neural network — each step "
                        "of the batch is one call of it —, 16 otherwise; the evidence is the same)")
    add_backend_options(p)
    p.add_argument("--stall-timeout", type=float_arg, default=600.0,
                   help="stop (exit 4) when no rollout finishes for this many seconds (default 600)")
    p.add_argument("--seed", type=int_arg, default=0, help="master seed of the campaign (default 0)")
    p.add_argument("--ledger", help="SQLite evidence ledger to write (default: keep evidence in memory only)")
    p.add_argument("--resume", action="store_true", help="continue the ledger's last (or --campaign) campaign")
    p.add_argument("--campaign", type=int_arg, help="campaign id to resume")
    p.add_argument("--on-error", choices=["fail", "abort"], default="fail",
                   help="an errored rollout counts unsafe (fail, default) or stops the campaign (abort)")
    p.add_argument("--trajectory", action="store_true", help="include q_n per n and the seeds in --json")
    p.add_argument("--real-outcomes", metavar="FILE",
                   help="outcomes of real trials (JSON Lines or CSV with a safe column): decide on the real system's "
                        "capability from them and the campaign's, the simulator discounted by how well the two agree "
                        "(the exit code is then that decision's)")
    p.add_argument("--regimes", metavar="PARAM:EDGES|scenarios",
                   help="approve only when the controller is fit in every regime: bins of a condition parameter "
                        "(wind_power:4,8 is three), or 'scenarios': the [[scenario]] tables of --conditions; judged by "
                        "a hierarchical Beta-binomial model (the exit code is then that decision's); without --fixed "
                        "the campaign stops on them")
    p.add_argument("--allocate", choices=["G", "least-settled"], default="G",
                   help="with --regimes (sequential): rows drawn from G (default), or allocated every 10 rollouts to "
                        "the regimes least settled, each row's ζ from its own regime (its scenario, or G given its "
                        "parameter's bin)")
    p.add_argument("--sim-discount-prior", type=discount_prior_arg, default=(1.0, 1.0), metavar="C,D",
                   help="Beta(C, D) prior on how much of the simulated evidence transfers (default 1,1: uniform)")
    add_quiet_option(p)
    p.add_argument("--summary-md", metavar="FILE",
                   help="append a Markdown summary to FILE (e.g. $GITHUB_STEP_SUMMARY): decision, n, S, q, "
                        "per-constraint pass rates")
    add_json_option(p)
    p.set_defaults(func=cmd_validate)
