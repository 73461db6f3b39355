"""Validation inside Stable-Baselines3's ``model.learn``: :class:`ClearanceCallback`.

Every ``every`` environment steps the callback validates the current policy (exported to
the numpy format on the fly, so the evidence is bitwise what its saved zip would give) on
the *same* seeds each time (common random numbers: checkpoints are compared on equal
terms), logs the approval probability, the decision and the safe rate to SB3's logger
(TensorBoard when configured), and keeps every :class:`~clearance.api.Verdict` in
``history``. Optionally it saves the first approved policy and stops training there::

    from clearance.integrations.sb3 import ClearanceCallback
    cb = ClearanceCallback(every=100_000, rollouts=100, conditions="paper", stop_on_approve=True,
                           save_path="approved.zip")
    model.learn(2_000_000, callback=cb)
    [(v.decision, v.successes) for v in cb.history]
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from clearance.api import Verdict, validate

#: Decisions as numbers for a scalar log (TensorBoard plots numbers).
DECISION_CODE = {"reject": -1.0, "continue": 0.0, "approve": 1.0}


class ClearanceCallback(BaseCallback):
    """Validate the policy being trained every ``every`` steps.

    Args:
        every: environment steps between validations (counted over all envs, as ``num_timesteps``);
            each multiple of ``every`` is validated at the next rollout boundary or at the end of
            ``learn``, after the policy update, so the policy validated is the one a checkpoint
            saved at that step count holds.
        rollouts: N_max of each validation.
        conditions: operating conditions (a preset or TOML file of ``domain``).
        seed: master seed, the same for every validation (common seeds).
        fixed: run all ``rollouts`` and decide at N_max (True), or stop at the sequential rule's
            stopping time (False).
        stop_on_approve: end training at the first approve.
        save_path: where to save the first approved model (``model.save``).
        domain, rule, workers: as :func:`clearance.validate`.
    """

    def __init__(self, every: int, rollouts: int = 100, conditions: str = "paper", seed: int = 0,
                 fixed: bool = True, stop_on_approve: bool = False, save_path: str | Path | None = None,
                 domain: str = "lunar-lander", rule: Any = None, workers: int | None = None, verbose: int = 0) -> None:
        super().__init__(verbose)
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            from clearance.errors import InvalidInputError, expected

            raise InvalidInputError(expected("every ≥ 1 environment steps", every))
        self.every = every
        self.rollouts = rollouts
        self.conditions = conditions
        self.seed = seed
        self.fixed = fixed
        self.stop_on_approve = stop_on_approve
        self.save_path = Path(save_path) if save_path is not None else None
        self.domain = domain
        self.rule = rule
        self.workers = workers
        self.history: list[Verdict] = []
        self.timesteps: list[int] = []
        self._next = every
        self._stop = False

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
        verdict = validate(self.model, domain=self.domain, conditions=self.conditions, seed=self.seed,
                           fixed=self.fixed, rule=self.rule, max_rollouts=self.rollouts,
                           min_rollouts=min(self.rollouts, 30) if self.rule is None else None, workers=self.workers)
        self.history.append(verdict)
        self.timesteps.append(int(self.num_timesteps))
        safe_rate = verdict.successes / verdict.trials if verdict.trials else 0.0
        self.logger.record("clearance/approval_probability", verdict.approval_probability)
        self.logger.record("clearance/decision", DECISION_CODE[verdict.decision])
        self.logger.record("clearance/safe_rate", safe_rate)
        self.logger.record("clearance/trials", verdict.trials)
        if self.verbose:
            print(f"clearance: {verdict.decision} at {self.num_timesteps} steps "
                  f"(S {verdict.successes}/{verdict.trials}, q {verdict.approval_probability:.4f})")
        if verdict.approved:
            if self.save_path is not None and not self.save_path.exists():
                self.model.save(self.save_path)
            self._stop = self.stop_on_approve
        return verdict

    def checkpoint_verdict(self) -> dict[str, Any]:
        """The verdict of the policy as it is now, for a checkpoint saved now: the last
        validation when it was at this step count, else a new one (a run's last, partial
        checkpoint falls between multiples of ``every``). ``clearance train`` records it."""
        if self.timesteps[-1:] != [int(self.num_timesteps)]:
            self.validate_now()
        v = self.history[-1]
        return {"conditions": self.conditions, "seed": self.seed, "rollouts": self.rollouts, "fixed": self.fixed,
                "decision": v.decision, "successes": v.successes, "trials": v.trials,
                "approval_probability": v.approval_probability, "false_approval_risk": v.false_approval_risk,
                "mean_reward": v.to_dict()["mean_reward"]}
