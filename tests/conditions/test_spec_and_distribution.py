import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from clearance.conditions import ConditionDistribution, Fixed, Normal, Uniform, parse_distribution
from clearance.errors import ConfigError
from clearance.safety import Constraint, SafetySpec, load_spec_toml, parse_spec


def test_constraint_kinds():
    assert Constraint("a", "x", "abs_max", 0.2, target=0.5).holds(0.65)
    assert not Constraint("a", "x", "abs_max", 0.2, target=0.5).holds(0.75)
    assert Constraint("b", "c", "min", 0.5).holds(0.5) and not Constraint("b", "c", "min", 0.5).holds(0.49)
    assert Constraint("c", "v", "max", 1.0).holds(1.0) and not Constraint("c", "v", "max", 1.0).holds(1.01)
    # a missing or non-finite quantity never passes
    assert not Constraint("d", "x", "abs_max", 1.0).holds(None)
    assert not Constraint("d", "x", "abs_max", 1.0).holds(float("nan"))


def test_joint_safety_is_the_intersection():
    spec = SafetySpec("s", (Constraint("a", "x", "abs_max", 0.2), Constraint("b", "c", "min", 0.5)))
    assert spec.evaluate({"x": 0.1, "c": 0.6}) == ({"a": True, "b": True}, True)
    assert spec.evaluate({"x": 0.3, "c": 0.6}) == ({"a": False, "b": True}, False)


def test_spec_toml(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('name = "strict"\n[[constraint]]\nname = "position"\nquantity = "x"\nabs_max = 0.1\n'
                 '[[constraint]]\nquantity = "c_left"\nmin = 0.8\n')
    spec = load_spec_toml(f)
    assert spec.name == "strict" and spec.names == ["position", "c_left"]
    assert spec.constraints[0].text() == "|x| ≤ 0.1"


@pytest.mark.parametrize(("entries", "message"), [
    ([], "expected a non-empty list of [[constraint]] tables"),
    ([{"quantity": "x"}], "expected exactly one of abs_max, min, max in constraint 1"),
    ([{"quantity": "x", "min": 1, "max": 2}], "expected exactly one of abs_max, min, max"),
    ([{"quantity": "x", "min": 1, "target": 0}], "expected target only with abs_max"),
    ([{"quantity": "x", "abs_max": -1}], "expected x.abs_max ≥ 0"),
    ([{"quantity": "x", "abs_max": 1, "colour": "red"}], "expected constraint keys among"),
    ([{"quantity": "x", "min": 1}, {"quantity": "x", "max": 2}], "expected distinct constraint names, got 'x'"),
    ([{"min": 1}], "expected a quantity name in constraint 1"),
])
def test_bad_specs(entries, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        parse_spec("t", entries)


def test_distribution_sampling_is_seeded_and_order_free():
    a = parse_distribution("a", {"w": {"uniform": [0, 8]}, "g": {"normal": [-10, 0.5]}, "on": True})
    b = parse_distribution("b", {"on": True, "g": {"normal": [-10, 0.5]}, "w": {"uniform": [0, 8]}})
    za = a.sample(np.random.default_rng(3))
    zb = b.sample(np.random.default_rng(3))
    assert za == zb and za["on"] is True


@given(lo=st.floats(-5, 5), width=st.floats(0, 5), seed=st.integers(0, 2**32 - 1))
def test_uniform_samples_in_support(lo, width, seed):
    u = Uniform(lo, lo + width)
    x = u.sample(np.random.default_rng(seed))
    assert lo <= x <= lo + width


def test_log_density_for_importance_weights():
    g = ConditionDistribution("g", {"w": Uniform(0, 8), "k": Fixed(1.0)})
    ld = g.log_density({"w": np.array([1.0, 9.0]), "k": np.array([1.0, 1.0])})
    assert ld[0] == pytest.approx(np.log(1 / 8)) and ld[1] == -np.inf
    n = Normal(0, 2).density(np.array([0.0]))
    assert n[0] == pytest.approx(1 / (2 * np.sqrt(2 * np.pi)))


def test_truncnormal_marginal_parses_samples_inside_and_refuses_bad_arguments():
    import numpy as np
    import pytest

    from clearance.conditions.distribution import TruncatedNormal, parse_marginal
    from clearance.errors import ConfigError

    m = parse_marginal("g", {"truncnormal": [-10.9, 0.1, -11.0, -9.0]})
    assert isinstance(m, TruncatedNormal) and m.support() == (-11.0, -9.0)
    x = np.array([m.sample(np.random.default_rng(i)) for i in range(200)])
    assert x.min() >= -11.0 and x.max() <= -9.0
    # The density integrates to 1 over the support (the truncation's normalizer).
    grid = np.linspace(-11.0, -9.0, 20001)
    assert abs(np.trapezoid(m.density(grid), grid) - 1) < 1e-6
    for bad in ([1, 2, 3], [0, 0, -1, 1], [0, 1, 1, 1]):
        with pytest.raises(ConfigError):
            parse_marginal("g", {"truncnormal": bad})


def test_the_safety_margin_is_non_negative_exactly_when_the_constraint_holds():
    from hypothesis import given
    from hypothesis import strategies as st

    from clearance.safety import Constraint

    @given(st.sampled_from(["abs_max", "min", "max"]), st.floats(0, 5), st.floats(-5, 5), st.floats(-10, 10))
    def check(kind, bound, target, value):
        c = Constraint("c", "q", kind, bound, target if kind == "abs_max" else 0.0)
        assert (c.margin(value) >= 0) == c.holds(value)

    check()
    assert Constraint("c", "q", "min", 0.5).margin(None) == -1.0
