"""Statistics core: posterior, decision rules, exact operating characteristics.

Imports only numpy and scipy (and ``clearance.errors``, which imports nothing); a test
checks that importing it loads neither gymnasium nor torch.
"""

from clearance.stats.boundary import ApprovalBoundary, approval_boundary, first_approval, smallest_approving_horizon
from clearance.stats.design import (
    Design,
    DesignRequirements,
    DesignResult,
    FixedNTest,
    calibrate_tau_accept,
    design_rule,
    fixed_n_test,
)
from clearance.stats.operating import (
    OperatingCharacteristics,
    false_approval_rate,
    monte_carlo_operating_characteristics,
    operating_characteristics,
)
from clearance.stats.optimal import OptimalDesign, optimal_test
from clearance.stats.planning import CampaignPlan, plan_campaign, smallest_max_rollouts
from clearance.stats.posterior import BetaPrior, Posterior, approval_probability, false_approval_risk, posterior
from clearance.stats.predictive import PredictiveProbability, predictive_probability
from clearance.stats.ranking import probability_best
from clearance.stats.rules import (
    RULE_NAMES,
    RULES,
    BayesianRule,
    BoundaryRule,
    ClopperPearsonRule,
    Decision,
    DecisionRule,
    EmpiricalRule,
    PosteriorRule,
    SPRTRule,
    SuccessRunRule,
    Thresholds,
    capped_min_rollouts,
    rule_from_description,
    success_run_length,
)
from clearance.stats.separation import Separation, separation
from clearance.stats.sequential import SequentialResult, SequentialStep, run_sequential

__all__ = [
    "capped_min_rollouts",
    "RULES",
    "RULE_NAMES",
    "ApprovalBoundary",
    "BayesianRule",
    "BetaPrior",
    "BoundaryRule",
    "CampaignPlan",
    "ClopperPearsonRule",
    "Decision",
    "DecisionRule",
    "Design",
    "DesignRequirements",
    "DesignResult",
    "EmpiricalRule",
    "FixedNTest",
    "OperatingCharacteristics",
    "OptimalDesign",
    "Posterior",
    "PosteriorRule",
    "PredictiveProbability",
    "posterior",
    "SPRTRule",
    "Separation",
    "SequentialResult",
    "SequentialStep",
    "SuccessRunRule",
    "Thresholds",
    "approval_boundary",
    "first_approval",
    "smallest_approving_horizon",
    "approval_probability",
    "calibrate_tau_accept",
    "design_rule",
    "false_approval_rate",
    "false_approval_risk",
    "fixed_n_test",
    "monte_carlo_operating_characteristics",
    "operating_characteristics",
    "optimal_test",
    "plan_campaign",
    "predictive_probability",
    "probability_best",
    "rule_from_description",
    "run_sequential",
    "separation",
    "smallest_max_rollouts",
    "success_run_length",
]
