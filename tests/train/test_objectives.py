"""The training objectives: spec shaping and Lagrange multipliers (clearance train --objective)."""

import math

import numpy as np
import pytest

from clearance.domains import get_domain, load_conditions
from clearance.safety import Constraint, SafetySpec
from clearance.train.objectives import Multipliers, ShapingParameters, SpecShaping, event_term, relative_use

P = ShapingParameters()
SPEED = Constraint("speed", "v", "abs_max", 0.2)
CONTACT = Constraint("contact", "c", "min", 0.5)


def test_relative_use_is_one_on_the_limit_of_every_kind():
    assert relative_use(SPEED, 0.2) == pytest.approx(1.0)
    assert relative_use(SPEED, -0.1) == pytest.approx(0.5)
    assert relative_use(CONTACT, 0.5) == pytest.approx(1.0)
    assert relative_use(Constraint("t", "q", "max", 2.0), 3.0) == pytest.approx(1.5)
    assert relative_use(SPEED, None) == math.inf and relative_use(SPEED, float("nan")) == math.inf


def test_event_term_pays_margin_and_charges_excess_up_to_the_cap():
    centre, edge, over, far = (event_term(SPEED, v, P) for v in (0.0, 0.2, 0.3, 5.0))
    assert centre == P.event_bonus and edge == pytest.approx(P.event_bonus / 2)
    assert over == pytest.approx(-P.event_penalty * 0.5)
    assert far == -P.event_cap and event_term(SPEED, None, P) == -P.event_cap


def test_multipliers_rise_on_violations_fall_when_satisfied_and_stay_in_bounds():
    spec = SafetySpec("s", (SPEED, CONTACT))
    m = Multipliers(spec, P)
    for _ in range(50):
        m.record({"speed": False, "contact": True})
    for _ in range(500):
        m.update()
    assert m.values["speed"] == P.multiplier_max and m.values["contact"] == 0.0
    for _ in range(P.multiplier_window):
        m.record({"speed": True, "contact": True})
    m.update()
    assert m.values["speed"] == pytest.approx(P.multiplier_max - P.multiplier_lr * P.cost_limit)


class _Sim:
    """A scripted simulator: the quantity v becomes known at step 2; Φ from a moving state."""

    def __init__(self, v):
        self.v, self.t = v, 0

    def partial_record(self):
        return {"v": self.v} if self.t >= 2 else {}

    def shaping_state(self):
        return {"v": 0.4 - 0.1 * self.t}, 0.5

    def outcome(self):
        from clearance.domains.base import EpisodeOutcome

        return EpisodeOutcome({"v": self.v}, 0.0, self.t, "rest")


def test_dense_shaping_telescopes_and_the_event_is_paid_once():
    spec = SafetySpec("s", (SPEED,))
    params = ShapingParameters(gamma=1.0)
    sim = _Sim(v=0.0)
    shaping = SpecShaping(spec, params)
    shaping.reset(sim)
    phi0 = -params.dense_weight * 0.5 * min(3.0, 0.4 / 0.2)
    total = 0.0
    for t in range(1, 5):
        sim.t = t
        total += shaping.step(sim, done=(t == 4))
    # With γ = 1 the dense terms sum to Φ(end) − Φ(start) = −Φ(start): the event bonus and the
    # safe bonus are all that is left.
    assert total == pytest.approx(-phi0 + params.event_bonus + params.safe_bonus)


def test_lander_exposes_touchdown_quantities_to_shaping():
    domain = get_domain("lunar-lander")
    sim = domain.make_simulator()
    sim.start(load_conditions(domain, "nominal").sample(np.random.default_rng(0)), 3, np.random.default_rng(1))
    assert sim.partial_record() == {}
    values, proximity = sim.shaping_state()
    assert set(values) == {"x", "vx", "vz", "theta"} and 0.0 < proximity < 1.0
    done = False
    while not done:
        _, done = sim.step(np.zeros(2))
    known = sim.partial_record()
    record = sim.outcome().record
    assert all(known[k] == record[k] for k in ("x", "vx", "vz", "theta"))
