"""End reasons are each domain's own words (issue 32): the protocol keeps only ``error``; a gym
domain speaks Gymnasium's ``terminated`` / ``truncated``; rows recorded under an earlier name
still audit and replay clean."""

import pytest

from clearance.audit import compare
from clearance.domains import get_domain, load_conditions
from clearance.domains.base import ERROR, EndReason, end_reason_problem, end_reasons_of, renamed_end_reason
from clearance.domains.gym_env import GymDomain
from clearance.errors import ConfigError, DomainError
from clearance.evidence.records import RolloutResult
from clearance.rollout import RolloutTask, run_inline
from clearance.safety import Constraint, SafetySpec
from clearance.train import env as train_env
from tests.fakes import CenteringController, FakeDomain, FaultPlan, env_seed_of

SURVIVES = SafetySpec("survives", (Constraint("survives", "length", "min", 1.0),))


def _domain(name):
    return GymDomain(name[4:]) if name.startswith("gym:") else get_domain(name)


def _rows(domain_name, controller, n=6, spec=SURVIVES):
    domain = _domain(domain_name)
    task = RolloutTask(domain, domain.builtin_controllers()[controller](), load_conditions(domain, "nominal")
                       if "nominal" in domain.presets() else load_conditions(domain, domain.default_conditions),
                       spec, master_seed=3, batch_size=3)
    return run_inline(task, range(n))


def test_a_fallen_pole_is_terminated_in_gym_and_pole_fell_in_the_built_in_never_a_rest():
    gym_rows = _rows("gym:CartPole-v1", "random")
    built_in = _rows("cart-pole", "random", spec=get_domain("cart-pole").default_spec())
    assert {r.end_reason for r in gym_rows} == {"terminated"}
    assert {r.end_reason for r in built_in} <= {"pole_fell", "out_of_bounds"} and "pole_fell" in {
        r.end_reason for r in built_in}


def test_a_walker_that_finished_its_course_is_terminated_with_its_last_reward_not_a_rest():
    import tests.domains.ending_envs  # noqa: F401 - registers the walkers

    finished = _rows("gym:FinishingWalker-v0", "random", n=2)
    fell = _rows("gym:FallingWalker-v0", "random", n=2)
    assert {r.end_reason for r in finished + fell} == {"terminated"}
    assert {r.record["last_reward"] for r in finished} == {0.3} and {r.record["last_reward"] for r in fell} == {-100.0}


@pytest.mark.parametrize("name", ["lunar-lander", "lunar-lander-discrete", "cart-pole", "calibration",
                                  "gym:Pendulum-v1"])
def test_every_built_in_domain_declares_its_end_reasons_and_the_protocol_adds_only_error(name):
    declared = end_reasons_of(_domain(name))
    assert declared is not None and ERROR in declared
    assert all(isinstance(r, EndReason) and r.meaning for r in declared.values())
    assert not declared[ERROR].truncated


def test_the_lander_time_limits_are_truncations_and_its_landings_are_not():
    declared = end_reasons_of(get_domain("lunar-lander"))
    assert {k for k, r in declared.items() if r.truncated} == {"timeout", "no_touchdown"}


def test_training_reads_truncation_from_the_domain_declaration():
    domain = get_domain("cart-pole")
    env = train_env.TestbedEnv(domain, load_conditions(domain, "nominal"), domain.default_spec(), seed=0, rank=0)
    assert env._truncations == {"timeout"}


def _row(end_reason):
    return RolloutResult(index=0, seed=1, conditions={}, record={}, flags={}, safe=True, reward=0.0, length=1,
                         end_reason=end_reason, wall_seconds=0.0)


@pytest.mark.parametrize("name, old, new", [("gym:CartPole-v1", "rest", "terminated"),
                                            ("gym:CartPole-v1", "timeout", "truncated"),
                                            ("cart-pole", "crash", "pole_fell"),
                                            ("calibration", "rest", "success")])
def test_a_row_recorded_under_the_old_name_compares_clean_and_a_wrong_one_does_not(name, old, new):
    domain = _domain(name)
    assert renamed_end_reason(domain, old) == new
    assert compare(_row(old), _row(new), domain) == []
    wrong = next(k for k in end_reasons_of(domain) if k not in (new, ERROR))
    assert compare(_row(wrong), _row(new), domain)


class _Declaring(FakeDomain):
    end_reasons = {"rest": EndReason("the walk ended")}


def test_a_domain_that_declares_its_end_reasons_is_held_to_them():
    domain = _Declaring(FaultPlan(crash_at={env_seed_of(11, 3): 2}))
    assert end_reason_problem(domain, "rest") is None and end_reason_problem(domain, ERROR) is None
    assert "among ['error', 'rest']" in end_reason_problem(domain, "crash")
    assert "among ['error', 'rest']" in end_reason_problem(domain, ["rest"])  # unhashable: refused, not a TypeError
    task = RolloutTask(domain, CenteringController(), load_conditions(domain, "default"), domain.default_spec(),
                       master_seed=11, batch_size=4)
    with pytest.raises(DomainError, match="an end reason among"):
        run_inline(task, range(6))  # rollout 3 crashes: a word the domain did not declare


def test_a_domain_that_declares_none_records_any_lower_case_word_and_refuses_others():
    domain = FakeDomain()
    assert end_reason_problem(domain, "crash") is None and end_reason_problem(domain, "goal_reached") is None
    for bad in ("Crash", "", "a b", 3, None, "x" * 33):
        assert end_reason_problem(domain, bad) is not None


def test_a_malformed_declaration_is_one_line():
    class Bad(FakeDomain):
        end_reasons = {"rest": "a sentence, not an EndReason"}

    with pytest.raises(ConfigError, match="as a mapping of lower-case words to EndReason"):
        end_reasons_of(Bad())
