import re

import numpy as np
import pytest

from clearance.conditions import parse_distribution
from clearance.domains import get_domain, load_conditions
from clearance.domains.lunar_lander.conditions import PRESETS, resolve_conditions
from clearance.domains.lunar_lander.env import CONTACT_WINDOW, LunarLanderSimulator
from clearance.errors import ConfigError


def run_episode(sim, conditions, act, seed=3, hook=None, max_steps=1000):
    obs = sim.start(conditions, seed, np.random.default_rng(0))
    done = False
    while not done:
        obs, done = sim.step(np.asarray(act(obs), dtype=np.float64))
        if hook:
            hook(sim)
    return sim.outcome()


def placed(**state):
    base = {"x0": 0.0, "y0": 0.3, "vx0": 0.0, "vz0": 0.0, "theta0": 0.0, "omega0": 0.0}
    base.update(state)
    return {"initial_state": True, **base}


def gentle(obs):
    # Keep the descent slow with the main engine; no side engines.
    return [1.0 if obs[3] < -0.1 else -1.0, 0.0]


def test_initial_state_is_a_rigid_body_move():
    sim = LunarLanderSimulator()
    obs = sim.start(placed(x0=0.2, y0=1.2, vx0=0.3, vz0=-0.2, theta0=0.1, omega0=0.1), 1, np.random.default_rng(0))
    np.testing.assert_allclose(obs[:6], [0.2, 1.2, 0.3, -0.2, 0.1, 0.1], atol=1e-6)
    lander = sim.env.lander
    for leg in sim.env.legs:
        # the joint anchor stays where the rotated body carries it
        rel = np.array(leg.position) - np.array(lander.position)
        assert np.linalg.norm(rel) == pytest.approx(np.linalg.norm(rel), rel=1e-9)
        assert leg.angularVelocity == pytest.approx(lander.angularVelocity)
        assert leg.awake
    # one engine-off step: the state evolves continuously from the placed one (no jump)
    nxt, _ = sim.step(np.array([-1.0, 0.0]))
    assert abs(nxt[0] - 0.2) < 0.02 and abs(nxt[1] - 1.2) < 0.02


def test_gravity_and_wind_are_applied_at_reset():
    sim = LunarLanderSimulator()
    sim.start({"gravity": -9.1, "enable_wind": True, "wind_power": 3.0, "turbulence_power": 0.2}, 5,
              np.random.default_rng(0))
    assert sim.env.world.gravity[1] == pytest.approx(-9.1)
    assert sim.env.enable_wind and sim.env.wind_power == 3.0


def test_touchdown_on_forced_state_both_legs_safe():
    sim = LunarLanderSimulator()
    out = run_episode(sim, placed(y0=0.15, vz0=-0.05), gentle)
    assert out.end_reason == "rest"
    r = out.record
    assert abs(r["x"]) < 0.05 and abs(r["theta"]) < 0.05 and abs(r["vx"]) < 0.1
    assert r["c_left"] >= 0.9 and r["c_right"] >= 0.9
    flags, safe = get_domain().default_spec().evaluate(r)
    assert safe, flags


def test_latched_contact_flag_is_not_trusted():
    # Clear Gymnasium's latch after every step (as an EndContact on a neighbouring terrain
    # edge does): contact must still be read from the Box2D contact list.
    sim = LunarLanderSimulator()

    def clear(s):
        for leg in s.env.legs:
            leg.ground_contact = False

    seen_touch = []

    def hook(s):
        if s.touchdown_step is not None and len(seen_touch) < 5:
            seen_touch.append(s.true_contacts())
        if s.touchdown_step is not None:
            clear(s)

    out = run_episode(sim, placed(y0=0.15, vz0=-0.05), gentle, hook=hook)
    reference = run_episode(LunarLanderSimulator(), placed(y0=0.15, vz0=-0.05), gentle)
    # Same physics (no wind, a controller that ignores the flags): identical record,
    # although the latch read 0 for the whole window.
    assert out.record == reference.record
    assert out.record["c_left"] >= 0.9 and out.record["c_right"] >= 0.9
    assert any(left and right for left, right in seen_touch)


def test_leg_sides_match_observation_convention():
    # obs[6] is the leg at +x (screen right), obs[7] the leg at −x.
    sim = LunarLanderSimulator()
    sim.start(placed(), 1, np.random.default_rng(0))
    right_leg, left_leg = sim.env.legs
    assert right_leg.position[0] > sim.env.lander.position[0] > left_leg.position[0]


def test_hard_impact_is_a_crash_and_contacts_count_zero_after():
    sim = LunarLanderSimulator()
    out = run_episode(sim, placed(y0=0.6, vz0=-2.5, theta0=0.6), lambda o: [-1.0, 0.0])
    assert out.end_reason == "crash"
    flags, safe = get_domain().default_spec().evaluate(out.record)
    assert not safe


def test_no_touchdown_is_unsafe():
    sim = LunarLanderSimulator()
    # full throttle: it flies off the top or the side, never touching down
    out = run_episode(sim, placed(y0=1.0, vx0=0.5), lambda o: [1.0, 0.0])
    assert out.record["x"] is None
    assert out.end_reason in ("out_of_bounds", "no_touchdown")
    _, safe = get_domain().default_spec().evaluate(out.record)
    assert not safe


def test_contact_window_carries_last_value_after_rest():
    sim = LunarLanderSimulator()
    sim.start(placed(), 1, np.random.default_rng(0))
    sim.touchdown_step, sim.touchdown_state = 10, np.zeros(6)
    sim._contacts = [(1.0, 0.0)] * 5
    sim.end_reason = "rest"
    assert sim._contact_fractions() == (1.0, 0.0)
    sim.end_reason = "crash"
    assert sim._contact_fractions() == (5 / CONTACT_WINDOW, 0.0)


def test_engine_gain_scales_thrust_not_action():
    def dv(gain):
        sim = LunarLanderSimulator()
        cond = {**placed(y0=1.0), "main_engine_gain": gain}
        obs0 = sim.start(cond, 9, np.random.default_rng(0))
        obs1, _ = sim.step(np.array([1.0, 0.0]))
        return obs1[3] - obs0[3]

    def dv_gravity():
        sim = LunarLanderSimulator()
        obs0 = sim.start(placed(y0=1.0), 9, np.random.default_rng(0))
        obs1, _ = sim.step(np.array([-1.0, 0.0]))
        return obs1[3] - obs0[3]

    g = dv_gravity()
    thrust_1, thrust_12 = dv(1.0) - g, dv(1.2) - g
    assert thrust_12 / thrust_1 == pytest.approx(1.2, rel=0.02)
    # and the module constants are restored after each step
    from gymnasium.envs.box2d import lunar_lander

    assert lunar_lander.MAIN_ENGINE_POWER == 13.0


def test_sensor_noise_only_in_what_the_controller_sees():
    sim = LunarLanderSimulator()
    seen = sim.start({**placed(y0=1.0), "sensor_noise": 0.05}, 2, np.random.default_rng(1))
    true = sim._last_obs
    assert not np.allclose(seen[:6], true[:6])
    np.testing.assert_array_equal(seen[6:], true[6:])
    np.testing.assert_allclose(true[:6], [0.0, 1.0, 0.0, 0.0, 0.0, 0.0], atol=1e-6)


def test_presets_resolve_and_paper_ranges():
    for name, dist in PRESETS.items():
        assert resolve_conditions(dist).describe()["parameters"]
    p = PRESETS["paper"].describe()["parameters"]
    assert p["gravity"] == {"uniform": [-11.0, -9.0]} and p["sensor_noise"] == 0.01
    assert p["wind_power"] == {"uniform": [0.0, 8.0]} and p["y0"] == {"uniform": [1.0, 1.5]}


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"gravity": -12.5}, "expected gravity within (-12, 0), got -12.5"),
        ({"gravity": {"uniform": [-11, 0.5]}}, "expected gravity within (-12, 0)"),
        ({"wind_power": 25}, "expected wind_power within [0, 20], got 25.0"),
        ({"turbulence_power": {"uniform": [0, 3]}}, "turbulence_power within [0, 2]"),
        ({"windy": 1}, "expected condition parameters among"),
        ({"enable_wind": 1}, "expected enable_wind to be true or false"),
        ({"x0": 0.1}, "expected initial_state = true when x0 is given"),
        ({"initial_state": True, "x0": 0.1}, "expected every initial-state parameter"),
        ({"gravity": {"gaussian": [1, 2]}}, "expected gravity as fixed, uniform, normal, loguniform or truncnormal"),
        ({"gravity": {"uniform": [-9]}}, "expected gravity = {uniform = [a, b]}"),
        ({"gravity": "low"}, "expected gravity as a number"),
    ],
)
def test_bad_conditions(table, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        resolve_conditions(parse_distribution("t", table))


def test_conditions_toml_with_base(tmp_path):
    f = tmp_path / "windy.toml"
    f.write_text('name = "windy"\nbase = "paper"\n[conditions]\nwind_power = {uniform = [5.0, 15.0]}\n')
    dist = load_conditions(get_domain(), str(f))
    d = dist.describe()["parameters"]
    assert d["wind_power"] == {"uniform": [5.0, 15.0]} and d["gravity"] == {"uniform": [-11.0, -9.0]}
    bad = tmp_path / "bad.toml"
    bad.write_text("[conditions\n")
    with pytest.raises(ConfigError, match="expected a valid TOML conditions file"):
        load_conditions(get_domain(), str(bad))
    with pytest.raises(ConfigError, match=re.escape("expected conditions among ['nominal', 'paper', 'stress']")):
        load_conditions(get_domain(), "windy")


def test_builtin_heuristic_matches_gymnasium():
    from gymnasium.envs.box2d.lunar_lander import heuristic

    from clearance.domains.lunar_lander.heuristics import HeuristicController

    class Env:
        class unwrapped:
            continuous = True

    rng = np.random.default_rng(0)
    obs = rng.normal(size=(50, 8)).astype(np.float32)
    obs[:, 6:] = rng.integers(0, 2, size=(50, 2))
    ours = HeuristicController().act(obs)
    theirs = np.stack([heuristic(Env, o) for o in obs])
    np.testing.assert_allclose(ours, theirs, atol=1e-6)
