"""``clearance spec check`` and the same check when a campaign starts (issue 33, item 1): a
constraint whose bound lies outside its quantity's range cannot decide, and is named."""

import json
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from clearance.domains.observations import observation_ranges
from clearance.safety.check import TOLERANCE, check_spec
from clearance.safety.spec import Constraint, SafetySpec
from tests.cli.helpers import assert_decided, run_cli

EXAMPLES = Path(__file__).parents[1] / "src" / "clearance" / "examples" / "specs"
#: The shipped example specs and the domains their first line names (those installed here).
SHIPPED = {"cartpole.toml": "gym:CartPole-v1", "mountaincar_continuous.toml": "gym:MountainCarContinuous-v0",
           "pendulum.toml": "gym:Pendulum-v1", "bipedal_walker.toml": "gym:BipedalWalker-v3",
           "goal_reaching.toml": "gym:highway_env:parking-v0"}
OLD_MOUNTAINCAR = """name = "reach the flag, gently"
[[constraint]]
name = "goal"
quantity = "terminated"
min = 1.0
[[constraint]]
name = "speed"
quantity = "obs.1.max_abs"
max = 0.07
"""


def test_the_old_mountaincar_speed_bound_is_named_as_vacuous(tmp_path):
    """Gymnasium clips MountainCar's velocity to ±0.07: that bound could never fail."""
    spec = tmp_path / "old.toml"
    spec.write_text(OLD_MOUNTAINCAR)
    r = run_cli("spec", "check", str(spec), "--domain", "gym:MountainCarContinuous-v0", "--json")
    assert r.returncode == 1, r.stderr
    problems = json.loads(r.stdout)["problems"]
    assert [(p["constraint"], p["problem"]) for p in problems] == [("speed", "cannot fail")]
    assert "[0, 0.07]" in problems[0]["why"]


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_every_shipped_example_spec_can_decide_on_its_domain(name):
    assert SHIPPED[name] in (EXAMPLES / name).read_text().splitlines()[0]
    r = run_cli("spec", "check", str(EXAMPLES / name), "--domain", SHIPPED[name])
    assert r.returncode == 0 and r.stdout.startswith("OK"), (r.stdout, r.stderr)


def test_a_campaign_names_a_constraint_that_cannot_decide_before_it_starts(tmp_path):
    spec = tmp_path / "old.toml"
    spec.write_text(OLD_MOUNTAINCAR)
    r = run_cli("validate", "--domain", "gym:MountainCarContinuous-v0", "--controller", "random", "--spec", str(spec),
                "--max-rollouts", "2", "--min-rollouts", "1", "--allow-no-approval", "--workers", "1", "--json")
    assert_decided(r)
    assert "constraint speed cannot fail: obs.1.max_abs ≤ 0.07" in r.stderr


def test_a_bad_spec_check_is_one_line():
    r = run_cli("spec", "check", "/nonexistent.toml", "--domain", "gym:CartPole-v1")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "expected" in r.stderr


bounds = st.floats(-1e6, 1e6, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(kind=st.sampled_from(["min", "max", "abs_max"]), bound=bounds, target=bounds,
       ends=st.tuples(bounds, bounds), at=st.lists(st.floats(0, 1), min_size=1, max_size=20))
def test_a_named_constraint_is_decided_by_its_range_alone(kind, bound, target, ends, at):
    """Property: "cannot fail" means every value in the range holds; "cannot pass", none does;
    and a constraint not named has, among values in its range, one that holds and one that
    does not (checked at the range's ends and a point inside the bound)."""
    if kind == "abs_max":
        bound = abs(bound)
    low, high = sorted(ends)
    c = Constraint("c", "q", kind, bound, target)
    found = check_spec(SafetySpec("s", (c,)), {"q": (low, high)})
    values = [low + a * (high - low) for a in at] + [low, high]
    if found and found[0].problem == "cannot fail":
        assert all(c.holds(v) for v in values if not _at_bound(v, c))
    elif found:
        assert not any(c.holds(v) for v in values)
    else:  # some value in the range passes, and one fails, up to the check's float32 slack
        slack = TOLERANCE * max(1.0, abs(bound))
        edge = c.bound if kind != "abs_max" else target + bound
        candidates = (low, high, min(max(edge, low), high), min(max(target, low), high))
        loose = Constraint("c", "q", kind, bound + slack if kind != "min" else bound - slack, target)
        tight = Constraint("c", "q", kind, {"min": bound + slack, "max": bound - slack,
                                            "abs_max": max(0.0, bound - slack)}[kind], target)
        assert any(loose.holds(v) for v in candidates)
        assert not all(tight.holds(v) for v in candidates)


def _at_bound(v, c):
    """Within the check's float32 slack of an edge (relative to the bound, as the check takes it)."""
    edges = [c.bound] if c.kind != "abs_max" else [c.target - c.bound, c.target + c.bound]
    slack = TOLERANCE * max(1.0, abs(c.bound))
    return any(abs(v - e) <= slack * (1 + 1e-9) for e in edges)


def test_observation_ranges_from_a_box():
    r = observation_ranges([-1.0, 0.5], [2.0, 3.0])
    assert r["obs.0.max_abs"] == (0.0, 2.0) and r["obs.1.max_abs"] == (0.5, 3.0)
    assert r["obs.1.final"] == (0.5, 3.0) and r["obs.0.tail_max_abs"] == (0.0, 2.0)


def test_the_api_warns_of_a_constraint_that_cannot_decide(tmp_path):
    import warnings


    spec = tmp_path / "old.toml"
    spec.write_text(OLD_MOUNTAINCAR)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        from clearance.api import settings

        settings("random", domain="gym:MountainCarContinuous-v0", spec=str(spec),
                           max_rollouts=2, min_rollouts=1, allow_no_approval=True)
    assert any("constraint speed cannot fail" in str(w.message) for w in caught)


def test_examples_are_named_and_copied_without_a_checkout(tmp_path):
    from clearance._files import examples

    r = run_cli("examples", "--json")
    listed = {e["name"] for e in json.loads(r.stdout)["examples"]}
    assert {f"example:{n}" for n in examples("specs")} <= listed and "demo:bc-expert2-ppo-250k" in listed
    assert run_cli("examples", "--copy", str(tmp_path / "mine")).returncode == 0
    assert (tmp_path / "mine" / "cartpole.toml").read_text() == examples("specs")["cartpole"].read_text()
    again = run_cli("examples", "--copy", str(tmp_path / "mine"))
    assert again.returncode == 2 and "--force" in again.stderr


@pytest.mark.parametrize("argv, fragment", [
    (["validate", "--controller", "tuned-heuristic", "--spec", "example:nope"], "shipped example specs"),
    (["validate", "--controller", "tuned-heuristic", "--conditions", "example:nope"], "shipped example conditions"),
    (["validate", "--controller", "demo:nope"], "shipped policies"),
])
def test_an_unknown_shipped_name_is_one_line(argv, fragment):
    r = run_cli(*argv)
    assert r.returncode == 2 and fragment in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
