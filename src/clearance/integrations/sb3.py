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
        every: environment steps between validations (counted over all envs, as ``num_timesteps``).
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

    def _on_step(self) -> bool:
        if self.num_timesteps < self._next:
            return True
        self._next = self.num_timesteps + self.every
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
            if self.stop_on_approve:
                return False
        return True
