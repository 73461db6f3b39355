"""Every shipped example spec judges what its comment says: an agent that solves the task passes it,
one that does not fails it (controllers in tests/domains/example_controllers.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

import clearance

SPECS = Path(__file__).resolve().parents[2] / "src" / "clearance" / "examples" / "specs"
CONTROLLERS = "tests.domains.example_controllers"


@pytest.mark.parametrize(("spec", "domain", "solver", "failure"), [
    ("pendulum.toml", "gym:Pendulum-v1", "pendulum_swing_up", "no_torque"),
    ("mountaincar_continuous.toml", "gym:MountainCarContinuous-v0", "push_with_the_velocity", "no_torque"),
])
def test_an_example_spec_approves_a_solver_and_rejects_a_failure(spec, domain, solver, failure):
    # Pendulum's spec judged the return (it measured the random start: SAC and PPO that end every
    # episode upright and still were 16/30); MountainCar's had a speed bound that could never fail.
    solved = clearance.validate(f"{CONTROLLERS}:{solver}", domain=domain, spec=SPECS / spec, workers=1)
    failed = clearance.validate(f"{CONTROLLERS}:{failure}", domain=domain, spec=SPECS / spec, workers=1)
    assert (solved.decision, solved.successes, solved.trials) == ("approve", 58, 58)
    assert (failed.decision, failed.successes) == ("reject", 0)


def test_the_walker_spec_tells_a_fall_from_a_finish():
    # "never falls" was `terminated ≤ 0`, and Gymnasium terminates a walker that reaches the end of
    # its course too: the RL Zoo walker was REJECT 0/30 with rows of reward 304 — successful walks.
    for env_id, safe in (("FinishingWalker-v0", True), ("FallingWalker-v0", False)):
        verdict = clearance.validate("random", domain=f"gym:tests.domains.ending_envs:{env_id}",
                                     spec=SPECS / "bipedal_walker.toml", workers=1, fixed=True, max_rollouts=3,
                                     min_rollouts=3, allow_no_approval=True)
        assert [r.safe for r in verdict.rollouts] == [safe] * 3
        assert all(r.record["terminated"] == 1.0 for r in verdict.rollouts)


@pytest.mark.parametrize("domain", ["gym:CartPole-v1", "cart-pole"])
def test_the_cartpole_spec_judges_alike_on_either_cartpole(domain):
    """One vocabulary (domains/observations.py): example:cartpole works on Gymnasium's CartPole and
    on the built-in one (which was refused: its own quantities only), approving a balancing PD law
    under nominal physics and rejecting random pushes."""
    balances = clearance.validate("pd" if domain == "cart-pole" else f"{CONTROLLERS}:balance_the_pole",
                                  domain=domain, spec="example:cartpole", conditions="nominal", workers=1)
    falls = clearance.validate("random", domain=domain, spec="example:cartpole", conditions="nominal", workers=1)
    assert (balances.decision, balances.successes, balances.trials) == ("approve", 58, 58)
    assert falls.decision == "reject" and falls.successes == 0
