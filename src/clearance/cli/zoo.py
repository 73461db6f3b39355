"""The zoo: export, train, study, demo."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from clearance.cli.common import (
    DECISION_EXIT,
    add_json_option,
    add_rule_options,
    console,
    console_err,
    emit,
    escape,
    int_arg,
    json_default,
    posterior_rule_from_args,
    versioned,
    workers_arg,
)
from clearance.cli.validate import make_backend
from clearance.errors import EXIT_CONTINUE, InvalidInputError, expected

if TYPE_CHECKING:
    from clearance.integrations.sb3 import ClearanceCallback
    from clearance.train.runner import TrainConfig


def cmd_export(args: argparse.Namespace) -> int:
    from clearance.policies.sb3 import read_sb3_zip

    out = Path(args.out)
    occupied = any(out.iterdir()) if out.is_dir() else out.exists()
    if occupied:  # never overwrite: an existing file, or a directory with anything in it
        raise InvalidInputError(expected("an output directory that is empty or does not exist", str(out)))
    model = Path(args.model)
    if not model.is_file():
        raise InvalidInputError(expected("an existing SB3 model zip", str(model)))
    policy = read_sb3_zip(model, name=args.name or model.stem)
    files = policy.save(out)
    payload = {"out": str(out), "name": policy.name, "files": [str(f) for f in files],
               "observation_dim": policy.observation_dim, "action_dim": policy.action_dim,
               "algorithm": policy.source.get("algorithm")}
    emit(args, payload, lambda: console().print(f"exported {policy.name} ({payload['algorithm']}) to {out}"))
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    from clearance.train.objectives import shaping_parameters
    from clearance.train.steps import parse_overrides, parse_steps

    timesteps = parse_steps(args.timesteps, "--timesteps")
    every = parse_steps(args.checkpoint_every, "--checkpoint-every")
    try:
        from clearance.train.runner import TrainConfig, train
    except ImportError as exc:  # pragma: no cover - the train extra missing
        raise InvalidInputError(expected("the train extra (pip install 'clearance[train]')", str(exc))) from None
    cfg = TrainConfig(algo=args.algo, timesteps=timesteps, checkpoint_every=every, conditions=args.conditions,
                      seed=args.seed, out=Path(args.out), n_envs=args.n_envs, resume=args.resume,
                      threads=args.threads, objective=args.objective,
                      hyperparameters=parse_overrides(args.hp or []),
                      shaping=shaping_parameters(parse_overrides(args.shaping or [])),
                      warm_start=args.warm_start, run_name=args.run_name,
                      warm_start_options=parse_overrides(args.warm_start_option or []))
    from clearance.domains import get_domain, load_conditions

    load_conditions(get_domain("lunar-lander"), cfg.conditions)  # bad conditions fail before any work
    import importlib.util

    if importlib.util.find_spec("stable_baselines3") is None:
        raise InvalidInputError(expected("stable-baselines3 installed (pip install 'clearance[train]')",
                                         "not installed"))
    manifest = train(cfg, show_progress=not args.json, validator=_checkpoint_validator(args, cfg))
    run = manifest["runs"][cfg.run]
    payload = {"out": str(cfg.out), "algo": cfg.algo, "checkpoints": run.get("checkpoints", []),
               "settings": run["settings"]}
    emit(args, payload, lambda: console().print(
        f"{cfg.algo}: {len(payload['checkpoints'])} checkpoints in {cfg.out} (manifest.json)"))
    return 0


def _checkpoint_validator(args: argparse.Namespace, cfg: TrainConfig) -> ClearanceCallback | None:
    """``--validate-rollouts N``: ClearanceCallback validates every checkpoint on N rollouts."""
    if args.validate_rollouts < 0:
        raise InvalidInputError(expected("--validate-rollouts ≥ 0", args.validate_rollouts))
    if not args.validate_rollouts:
        if args.validate_select:
            raise InvalidInputError(expected("--validate-select with --validate-rollouts N (each table's horizon)",
                                             "no --validate-rollouts"))
        return None
    from clearance.integrations.sb3 import ClearanceCallback

    return ClearanceCallback(every=cfg.checkpoint_every, rollouts=args.validate_rollouts, conditions=cfg.conditions,
                             seed=args.validate_seed, fixed=not args.validate_select, select=args.validate_select)


def cmd_study(args: argparse.Namespace) -> int:
    from clearance.study.protocol import StudyConfig, run_study

    rule = posterior_rule_from_args(args)
    cfg = StudyConfig(zoo=Path(args.zoo), out=Path(args.out), conditions=args.conditions,
                      reference_rollouts=args.reference_rollouts, shift_rollouts=args.shift_rollouts,
                      workers=args.workers, quick=args.quick,
                      seed=args.seed, rule=rule, backend=make_backend(args), baselines=tuple(args.baseline),
                      falsify_budget=args.falsify_budget, estimate_budget=args.estimate_budget,
                      sensitivity_samples=args.sensitivity_samples)
    from clearance.domains import get_domain, load_conditions

    load_conditions(get_domain("lunar-lander"), cfg.conditions)
    from clearance.report.study import write_study

    quiet = args.json
    result = write_study(run_study(cfg, log=(lambda m: None) if quiet else (lambda m: console_err().print(m))))
    payload = {"out": str(cfg.out), "index": str(cfg.out / "index.html"), **result}
    emit(args, payload, lambda: console().print(
        f"study of {len(result['controllers'])} controllers in {result['wall_seconds']:.0f} s → {cfg.out}/index.html"))
    return 0


def strongest_zoo_checkpoint(zoo: Path = Path("models"), study: Path = Path("study"), *,
                             safe: bool | None = None) -> Path | None:
    """The zoo's strongest checkpoint: the study's (highest reference capability) if a study
    was run, else the highest safe-landing rate seen during training. ``safe`` picks among the
    safety-aware runs (True), the reward zoo (False) or all (None)."""
    try:
        manifest = json.loads((zoo / "manifest.json").read_text())
    except (OSError, ValueError):
        return None

    def wanted(c: dict) -> bool:
        reward_zoo = c.get("run", c["algo"]) == c["algo"]
        return safe is None or reward_zoo != safe

    entries = {c["name"]: c for c in manifest.get("controllers", []) if wanted(c)}
    if not entries:
        return None
    try:
        summary = json.loads((study / "study.json").read_text())
        ranked = [summary["strongest"]] if safe is None else list(summary.get("strongest_by_run", {}).values())
        known = [n for n in ranked if n in entries and (zoo / entries[n]["dir"]).is_dir()]
        if known:
            caps = {r["controller"]: r.get("posterior mean", 0.0) for r in summary.get("ranking", [])}
            best = max(known, key=lambda n: caps.get(n, 0.0))
            return zoo / entries[best]["dir"]
    except (OSError, ValueError, KeyError, TypeError):
        pass
    rates = {ck["name"]: ck.get("training_safe_rate") or 0.0
             for run in manifest.get("runs", {}).values() for ck in run.get("checkpoints", [])}
    name = max(entries, key=lambda n: (rates.get(n, 0.0), entries[n]["timesteps"]))
    path = zoo / entries[name]["dir"]
    return path if path.is_dir() else None


#: The demo's two checkpoints, shipped in the package (``clearance/demo/``, exported numpy
#: policies, 32 KB each) so that ``clearance demo`` is the same from a checkout and from
#: ``pip install clearance``: the study's strongest reward-zoo and safe-zoo checkpoints
#: (``tests/test_packaging.py`` checks they still are).
DEMO = (("reward zoo", "ppo-4M"), ("safe zoo", "bc-expert2-ppo-250k"))


def demo_checkpoint(name: str) -> Path:
    from importlib.resources import files

    return Path(str(files("clearance") / "demo" / name))


def cmd_demo(args: argparse.Namespace) -> int:
    """The main job on built-in defaults: the strongest reward-zoo checkpoint (high reward) and the
    strongest safety-aware checkpoint validated side by side under `paper` — each the campaign
    ``clearance.validate(checkpoint, conditions="paper")`` runs, printed as ``validate`` prints it.
    The exit code is the last verdict's."""
    from clearance.api import Verdict, settings
    from clearance.cli.validate import print_validation, run_with_progress

    verdicts, code = [], EXIT_CONTINUE
    for label, name in DEMO:
        path = demo_checkpoint(name)
        s = settings(str(path) if path else "tuned-heuristic", conditions="paper", seed=0)
        if not args.json:
            console().print(f"[bold]{label}[/]: {escape(str(path or 'tuned-heuristic'))}")
        verdict = Verdict.from_summary(run_with_progress(s, quiet=args.verbosity < 0 or args.json,
                                                         label=s.controller.name), s.rule)
        code = DECISION_EXIT[verdict.deployment_decision]
        if args.json:  # one JSON object for the whole demo
            verdicts.append({"zoo": label, **verdict.to_dict()})
        else:
            print_validation(verdict)
    if args.json:
        sys.stdout.write(json.dumps(versioned(args, {"demo": verdicts}), indent=2, default=json_default) + "\n")
    else:
        console().print("\nReward and empirical success are not deployment readiness: each decision above comes "
                        "from q = P(p ≥ p0 | evidence), not from the reward or p̂.")
    return code


def register(sub: argparse._SubParsersAction) -> None:
    """Add this family's commands (each parser beside its handler, above)."""
    p = sub.add_parser("export", help="export a SB3 zip to the numpy policy format (no pickle)")
    p.add_argument("model", help="SB3 model zip")
    p.add_argument("out", help="output directory")
    p.add_argument("--name", help="controller name stored in the export (default: the file stem)")
    add_json_option(p)
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("train", help="train PPO or SAC on the testbed with frozen checkpoints (the zoo)")
    p.add_argument("--algo", choices=["ppo", "sac"], required=True)
    p.add_argument("--timesteps", default="10M", help="total steps: 10M, 2.5e6, 500k (default 10M)")
    p.add_argument("--checkpoint-every", default="1M", help="freeze a checkpoint every … steps (default 1M)")
    p.add_argument("--conditions", default="paper", help="operating conditions during training (default paper)")
    p.add_argument("--seed", type=int_arg, default=0)
    p.add_argument("--out", default="models", help="zoo directory (default models/)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    p.add_argument("--n-envs", type=int_arg, help="parallel environments (default: 16 for PPO, 4 for SAC)")
    p.add_argument("--threads", type=int_arg, default=1, help="torch threads (default 1)")
    p.add_argument("--objective", choices=["reward", "spec", "lagrangian"], default="reward",
                   help="reward: the domain's reward (the reward zoo); spec: plus shaping from the safety spec "
                        "(the safe zoo, safe-ALGO-…); lagrangian: spec plus learned per-constraint multipliers")
    p.add_argument("--warm-start", metavar="CONTROLLER",
                   help="behaviour-clone this built-in controller (with DAgger) before RL, e.g. tuned-heuristic")
    p.add_argument("--warm-start-option", action="append", metavar="KEY=VALUE",
                   help="override one warm-start setting, e.g. action_std=0.05 or critic_warmup_steps=500000")
    p.add_argument("--run-name", help="the run's name in the manifest and its checkpoints' prefix "
                                      "(default: ppo, safe-ppo, lagrangian-ppo by objective)")
    p.add_argument("--shaping", action="append", metavar="KEY=VALUE",
                   help="override one shaping parameter of --objective spec/lagrangian (repeatable), e.g. "
                        "--shaping safe_bonus=200 --shaping multiplier_lr=0.2")
    p.add_argument("--validate-rollouts", type=int_arg, default=0, metavar="N",
                   help="validate every checkpoint on N rollouts under --conditions (fixed N, the paper's rule; "
                        "the verdict goes into the manifest; default 0: none)")
    p.add_argument("--validate-seed", type=int_arg, default=0, help="master seed of those validations (default 0)")
    p.add_argument("--validate-select", action="store_true",
                   help="the checkpoints are candidates of a selection: the j-th is judged sequentially by the optimal "
                        "table for 0.05 / (j (j+1)) on N rollouts, so approving any unfit checkpoint of the run has "
                        "probability ≤ 0.05")
    p.add_argument("--hp", action="append", metavar="KEY=VALUE",
                   help="override one hyperparameter (repeatable), e.g. --hp ent_coef=0.001 --hp net_arch=[128,128]")
    add_json_option(p)
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("study", help="the paper's protocol over a zoo: tables, figures, README, index.html")
    p.add_argument("--zoo", default="models", help="zoo directory with manifest.json (default models/)")
    p.add_argument("--conditions", default="paper")
    p.add_argument("--out", default="study", help="output directory (default study/); its ledger is reused")
    p.add_argument("--reference-rollouts", type=int_arg, default=1000)
    p.add_argument("--shift-rollouts", type=int_arg, default=1000,
                   help="rollouts of each distribution-shift campaign (the strongest checkpoints under every preset)")
    p.add_argument("--workers", type=workers_arg)
    p.add_argument("--seed", type=int_arg, default=0)
    p.add_argument("--quick", action="store_true", help="first and last checkpoint per algorithm, few rollouts")
    p.add_argument("--falsify-budget", type=int_arg, default=1000,
                   help="rollouts of each falsification search in the study's falsification section (0: no section)")
    p.add_argument("--estimate-budget", type=int_arg, default=4000,
                   help="rollouts at most of each importance-sampling estimate in that section")
    p.add_argument("--sensitivity-samples", type=int_arg, default=256,
                   help="rows of the Saltelli design of the baseline's Sobol' indices (a power of 2; 0: none)")
    p.add_argument("--baseline", nargs="*", default=["tuned-heuristic"],
                   help="built-in controllers studied beside the zoo (default: tuned-heuristic; none: --baseline)")
    p.add_argument("--backend", choices=["local", "ray"], default="local")
    p.add_argument("--address", help="Ray to use (with --backend ray): local, auto or HOST:PORT; default RAY_ADDRESS, "
                                     "else local")
    add_rule_options(p)
    add_json_option(p)
    p.set_defaults(func=cmd_study)

    p = sub.add_parser("demo", help="the main job on built-in defaults (what `make demo` runs)")
    add_json_option(p)
    p.set_defaults(func=cmd_demo)
