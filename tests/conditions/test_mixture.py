"""G as a mixture of named components (scenario suites, named regimes): parsed, recorded, drawn."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from clearance.conditions import (
    ConditionDistribution,
    Fixed,
    Mixture,
    Uniform,
    load_distribution_toml,
    parse_distribution,
)
from clearance.errors import ConfigError
from clearance.rollout.seeds import rollout_seeds


def _suite(weights=(0.6, 0.3, 0.1)) -> Mixture:
    parts = [ConditionDistribution("calm", {"wind": Fixed(0.0), "gain": Uniform(0.9, 1.1)}),
             ConditionDistribution("gusty", {"wind": Uniform(5.0, 10.0), "gain": Fixed(1.0)}),
             ConditionDistribution("storm", {"wind": Uniform(15.0, 20.0), "gain": Fixed(1.0)})]
    return Mixture.of("suite", parts, weights)


def test_a_recorded_mixture_is_the_same_distribution_draw_for_draw():
    g = _suite()
    again = parse_distribution(g.name, g.describe()["parameters"])
    assert isinstance(again, Mixture) and again.labels == g.labels and again.weights == pytest.approx(g.weights)
    for i in range(50):
        assert g.sample(rollout_seeds(7, i).condition_rng) == again.sample(rollout_seeds(7, i).condition_rng)


def test_a_rows_component_is_its_condition_streams_first_uniform():
    g = _suite()
    for i in range(200):
        j = g.component_of(rollout_seeds(3, i).condition_rng)
        zeta = g.sample(rollout_seeds(3, i).condition_rng)
        lo, hi = g.components[j].marginals["wind"].support()
        assert lo <= zeta["wind"] <= hi


def test_components_are_drawn_by_their_weights():
    g = _suite()
    counts = np.bincount([g.component_of(rollout_seeds(11, i).condition_rng) for i in range(6000)], minlength=3)
    expected = 6000 * np.array(g.weights)
    assert np.all(np.abs(counts - expected) < 4 * np.sqrt(expected * (1 - np.array(g.weights))))  # 4 sd


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.01, 100.0), min_size=1, max_size=6))
def test_weights_are_shares_and_every_draw_is_a_component(weights):
    parts = [ConditionDistribution(f"s{k}", {"x": Fixed(float(k))}) for k in range(len(weights))]
    g = Mixture.of("m", parts, weights)
    assert sum(g.weights) == pytest.approx(1.0)
    for i in range(20):
        assert g.sample(rollout_seeds(1, i).condition_rng)["x"] in range(len(weights))


def test_its_marginals_span_the_components_for_range_checks():
    g = _suite()
    assert g.marginals["wind"].support() == (0.0, 20.0) and isinstance(g.marginals["gain"], Uniform)


def test_a_scenarios_file_reads_as_a_mixture(tmp_path):
    path = tmp_path / "suite.toml"
    path.write_text('name = "s"\nbase = "paper"\n[[scenario]]\nname = "a"\nweight = 3\nconditions = { wind_power = 1.0 }\n'
                    '[[scenario]]\nname = "b"\nconditions = { wind_power = { uniform = [2.0, 4.0] } }\n')
    g = load_distribution_toml(path)
    assert isinstance(g, Mixture) and g.labels == ("a", "b") and g.weights == pytest.approx((0.75, 0.25))
    assert g.base == "paper" and all(c.base == "paper" for c in g.components)


@pytest.mark.parametrize(("text", "fragment"), [
    ('[conditions]\nx = 1.0\n[[scenario]]\nname = "a"\n', "one of the two"),
    ('[[scenario]]\nname = "a"\n[[scenario]]\nname = "a"\n', "differ"),
    ('[[scenario]]\nname = "a"\nweight = 0\n', "positive finite weight"),
    ('[[scenario]]\nname = "a"\nweight = true\n', "positive finite weight"),
    ('[[scenario]]\nname = "a"\nrepeats = 2\n', "name, weight, conditions and seeds"),
    ('[[scenario]]\nname = "a"\nseeds = [1, 2]\n', 'allocation = "cycle" for scenarios that name their seeds'),
    ('[[scenario]]\nname = 3\n', "scenario name"),
    ('allocation = "cycle"\n[[scenario]]\nname = "a"\nweight = 2\n[[scenario]]\nname = "b"\n', "equal weights"),
    ('allocation = "round-robin"\n[[scenario]]\nname = "a"\n', "allocation among"),
    ('allocation = "cycle"\n[conditions]\nx = 1.0\n', "only beside"),
])
def test_bad_scenario_files_are_refused_by_what_is_wrong(tmp_path, text, fragment):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=fragment):
        load_distribution_toml(path)


def test_resolved_components_must_set_the_same_parameters():
    with pytest.raises(ConfigError, match="same parameters"):
        Mixture.of("m", [ConditionDistribution("a", {"x": Fixed(1.0)}), ConditionDistribution("b", {"y": Fixed(1.0)})])


def test_a_search_over_a_mixture_is_refused():
    from clearance.search.space import SearchSpace

    with pytest.raises(ConfigError, match="product distribution"):
        SearchSpace.of(_suite())


def test_a_cycled_suite_runs_its_scenarios_in_turn_and_records_it(tmp_path):
    path = tmp_path / "suite.toml"
    path.write_text('allocation = "cycle"\n' + "".join(
        f'[[scenario]]\nname = "s{k}"\nconditions = {{ wind = {float(k)} }}\n' for k in range(3)))
    g = load_distribution_toml(path)
    assert isinstance(g, Mixture) and g.cycle
    drawn = [g.sample_at(i, rollout_seeds(2, i).condition_rng)["wind"] for i in range(9)]
    assert drawn == [0.0, 1.0, 2.0] * 3
    again = parse_distribution(g.name, g.describe()["parameters"])
    assert isinstance(again, Mixture) and again.cycle and again.component_at(7, rollout_seeds(2, 7).condition_rng) == 1
