"""Validation inside Stable-Baselines3's ``model.learn``: :class:`ClearanceCallback`.

Every ``every`` environment steps the callback validates the current policy (exported to
the numpy format on the fly, so the evidence is bitwise what its saved zip would give) on
the *same* seeds each time (common random numbers: checkpoints are compared on equal
terms), logs q_n, 1 − q_n, the decision, the safe rate and each constraint's pass rate to
SB3's logger under ``clearance/`` (so they appear in TensorBoard, CSV or any output SB3 is
configured with; written at the step they were measured), optionally to MLflow
(``mlflow=True``), and keeps every :class:`~clearance.api.Verdict` in ``history``. Optionally it saves the first approved policy and stops training there::

    from clearance.integrations.sb3 import ClearanceCallback
    cb = ClearanceCallback(every=100_000, rollouts=100, conditions="paper", stop_on_approve=True,
                           save_path="approved.zip")
    model.learn(2_000_000, callback=cb)
    [(v.decision, v.successes) for v in cb.history]

With ``select=True`` the checkpoints are candidates of a selection with a family-wise
guarantee: the j-th validation is judged by the optimal boundary table for α_j = α / (j (j+1))
(``stats.selection.spending_alpha``: the shares sum below α however many checkpoints come),
run sequentially to its decision, so P(approving any checkpoint whose p < p0) ≤ α over the
whole run. ``selected`` is the first approved checkpoint (its step count and verdict).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from clearance.api import Verdict, validate

#: Decisions as numbers for a scalar log (TensorBoard plots numbers).
DECISION_CODE = {"reject": -1.0, "continue": 0.0, "approve": 1.0}


def scalars_of(verdict: Verdict) -> dict[str, float]:
    """What the callback logs of a verdict, by name: q_n, 1 − q_n, the decision (−1 reject, 0
    continue, 1 approve), the safe rate, n, and ``pass_rate/<constraint>`` for each constraint."""
    scalars = {"clearance/approval_probability": float(verdict.approval_probability),
               "clearance/false_approval_risk": float(verdict.false_approval_risk),
               "clearance/decision": DECISION_CODE[verdict.decision],
               "clearance/safe_rate": verdict.successes / verdict.trials if verdict.trials else 0.0,
               "clearance/trials": float(verdict.trials)}
    for name, rate in verdict.constraint_pass_rates.items():
        if rate is not None:
            scalars[f"clearance/pass_rate/{name}"] = float(rate)
    return scalars


class ClearanceCallback(BaseCallback):
    """Validate the policy being trained every ``every`` steps.

    Args:
        every: environment steps between validations (counted over all envs, as ``num_timesteps``);
            each multiple of ``every`` is validated at the next rollout boundary or at the end of
            ``learn``, after the policy update, so the policy validated is the one a checkpoint
            saved at that step count holds.
        rollouts: N_max of each validation.
        conditions: operating conditions (a preset or TOML file of ``domain``; None: the domain's default,
            ``paper`` on the lander).
        seed: master seed, the same for every validation (common seeds).
        fixed: run all ``rollouts`` and decide at N_max (True), or stop at the sequential rule's
            stopping time (False).
        stop_on_approve: end training at the first approve.
        save_path: where to save the first approved model (``model.save``).
        domain: as :func:`clearance.validate`; None (default): the environment the model trains on
            (``model.get_env()``'s id: the lander — its discrete twin for a discrete model —, a
            built-in domain of that id, else ``gym:ID``).
        spec: the safety spec (a TOML file or a SafetySpec; None: the domain's default; a ``gym:``
            domain needs one).
        rule, workers: as :func:`clearance.validate`. The rule is checked when the callback is made:
            one under which no outcome approves is refused then, not after training started, unless
            ``allow_no_approval`` (each validation is then a measurement: q and the safe rate logged).
        select: judge the j-th validation by the optimal table for α / (j (j+1)) (see the module);
            ``rollouts`` is then that table's horizon, and ``rule`` and ``fixed`` do not apply.
        alpha, p0, p1, power: the selection's family-wise α and each table's requirements.
        mlflow: also log the same scalars to MLflow's active run (``mlflow.log_metrics``; one is
            started if none is); refused when the callback is made if mlflow is not installed.
    """

    def __init__(self, every: int, rollouts: int = 100, conditions: str | None = None, seed: int = 0,
                 fixed: bool = True, stop_on_approve: bool = False, save_path: str | Path | None = None,
                 domain: str | None = None, rule: Any = None, workers: int | None = None, verbose: int = 0,
                 select: bool = False, alpha: float = 0.05, p0: float = 0.95, p1: float = 0.99,
                 power: float = 0.8, spec: Any = None, allow_no_approval: bool = False, mlflow: bool = False) -> None:
        super().__init__(verbose)
        from clearance.errors import InvalidInputError, expected

        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise InvalidInputError(expected("every ≥ 1 environment steps", every))
        if select and rule is not None:
            raise InvalidInputError(expected("no rule with select=True (each checkpoint gets its share of alpha)",
                                             rule))
        self.select = select
        self.requirements = {"alpha": alpha, "p0": p0, "p1": p1, "power": power}
        self.rollouts = rollouts
        self.fixed = fixed
        self.rule = rule
        self.allow_no_approval = allow_no_approval
        self._check_settings()
        self._mlflow = None
        if mlflow:
            from clearance._imports import optional_import

            self._mlflow = optional_import("mlflow", "ClearanceCallback(mlflow=True)", None)
        #: The selection: the first approved checkpoint {"timesteps", "candidate", "alpha_share", "verdict"}.
        self.selected: dict[str, Any] | None = None
        self.alpha_shares: list[float] = []
        self.every = every
        self.conditions = conditions
        self.seed = seed
        self.stop_on_approve = stop_on_approve
        self.save_path = Path(save_path) if save_path is not None else None
        self.domain = domain
        self.spec = spec
        self.workers = workers
        self.history: list[Verdict] = []
        self.timesteps: list[int] = []
        self._next = every
        self._stop = False

    def _check_settings(self) -> None:
        """Refuse now, before any training, what would fail at the first validation: requirements
        outside (0, 1), and a rule under which no outcome approves (``stop_on_approve`` would
        never stop)."""
        from clearance.api import rule_for
        from clearance.stats._checks import check_count, check_open_unit
        from clearance.stats.boundary import check_can_approve

        for name, value in self.requirements.items():
            check_open_unit(name, value)
        check_count("rollouts", self.rollouts, minimum=1)
        if not self.select and not self.allow_no_approval:
            check_can_approve(rule_for(self.rule, min(self.rollouts, 30) if self.rule is None else None,
                                       self.rollouts), fixed=self.fixed)

    def _domain(self) -> str | None:
        """``domain``, else the one of the environment the model trains on."""
        if self.domain is not None:
            return self.domain
        from clearance.runs.run_domain import domain_of_training_env

        env = self.model.get_env() if self.model is not None else None
        try:
            spec = env.get_attr("spec", [0])[0] if env is not None else None
        except (AttributeError, IndexError):
            spec = None
        return domain_of_training_env(getattr(spec, "id", None))

    def _on_training_start(self) -> None:
        # The next multiple of ``every`` above the model's step count (a resumed model, or
        # a model trained in segments as ``clearance train`` does, keeps its schedule).
        self._next = (int(self.num_timesteps) // self.every + 1) * self.every

    def _on_step(self) -> bool:
        return not self._stop

    def _on_rollout_start(self) -> None:
        self._validate_if_due()

    def _on_training_end(self) -> None:
        self._validate_if_due()

    def _validate_if_due(self) -> None:
        # Validation waits for a rollout boundary, after the update that followed the step
        # count crossing the multiple of ``every``: the policy validated is the one a
        # checkpoint saved at that step count holds (PPO updates after its rollout, SAC
        # after its train_freq steps), not the one that collected the last steps.
        if self.num_timesteps >= self._next:
            self._next = (int(self.num_timesteps) // self.every + 1) * self.every
            self.validate_now()

    def validate_now(self) -> Verdict:
        """Validate the policy as it is now; log it, keep it in ``history``, save it at the
        first approve and ask training to stop when ``stop_on_approve``."""
        if self.select:
            verdict = validate(self.model, domain=self._domain(), conditions=self.conditions, seed=self.seed,
                               spec=self.spec, rule=self._selection_rule(len(self.history) + 1),
                               workers=self.workers)
        else:
            verdict = validate(self.model, domain=self._domain(), conditions=self.conditions, seed=self.seed,
                               spec=self.spec, fixed=self.fixed, rule=self.rule, max_rollouts=self.rollouts,
                               min_rollouts=min(self.rollouts, 30) if self.rule is None else None,
                               workers=self.workers, allow_no_approval=self.allow_no_approval)
        self.history.append(verdict)
        self.timesteps.append(int(self.num_timesteps))
        self._log(verdict)
        if self.verbose:
            print(f"clearance: {verdict.decision} at {self.num_timesteps} steps "
                  f"(S {verdict.successes}/{verdict.trials}, q {verdict.approval_probability:.4f})")
        if verdict.approved:
            if self.save_path is not None and not self.save_path.exists():
                self.model.save(self.save_path)
            self._stop = self.stop_on_approve
            if self.select and self.selected is None:
                self.selected = {"timesteps": int(self.num_timesteps), "candidate": len(self.history),
                                 "alpha_share": self.alpha_shares[-1], "verdict": verdict}
        return verdict

    def _log(self, verdict: Verdict) -> None:
        """The verdict's scalars to SB3's logger (dumped now, at this step count, so a run that
        ends before SB3's next dump still writes them) and to MLflow when asked."""
        scalars = scalars_of(verdict)
        for name, value in scalars.items():
            self.logger.record(name, value)
        self.logger.dump(step=int(self.num_timesteps))
        if self._mlflow is not None:
            # MLflow's metric names allow letters, digits, _ - . / and spaces.
            self._mlflow.log_metrics(scalars, step=int(self.num_timesteps))

    def _selection_rule(self, j: int) -> Any:
        """The optimal table for the j-th checkpoint's share α / (j (j+1)) (designed once per share)."""
        from clearance.stats import optimal_test
        from clearance.stats.selection import spending_alpha

        share = spending_alpha(self.requirements["alpha"], j)
        self.alpha_shares.append(share)
        return optimal_test(p0=self.requirements["p0"], alpha=share, p1=self.requirements["p1"],
                            power=self.requirements["power"], max_rollouts=self.rollouts).rule

    def checkpoint_verdict(self) -> dict[str, Any]:
        """The verdict of the policy as it is now, for a checkpoint saved now: the last
        validation when it was at this step count, else a new one (a run's last, partial
        checkpoint falls between multiples of ``every``). ``clearance train`` records it."""
        if self.timesteps[-1:] != [int(self.num_timesteps)]:
            self.validate_now()
        v = self.history[-1]
        record = {"conditions": v.to_dict()["conditions"], "seed": self.seed, "rollouts": self.rollouts,
                  "fixed": self.fixed and not self.select, "decision": v.decision, "successes": v.successes,
                  "trials": v.trials, "approval_probability": v.approval_probability,
                  "false_approval_risk": v.false_approval_risk, "mean_reward": v.to_dict()["mean_reward"]}
        if self.select:  # this checkpoint's share of the run's family-wise α
            record.update(select_candidate=len(self.history), alpha_share=self.alpha_shares[-1],
                          family_wise_alpha=self.requirements["alpha"])
        return record
