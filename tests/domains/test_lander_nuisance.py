"""LunarLander's nuisance by role, pinned against Gymnasium's own generator.

The feed that stands in for ``np_random`` in a steered rollout must hand out exactly what
Gymnasium's ``reset(seed=env_seed)`` generator gives, in Gymnasium's order: the terrain, the
initial push, the wind phases, then two dispersion draws per step. A steered rollout whose
dispersion is not moved is bit for bit the plain rollout; an untilted proposal moves nothing."""

import hashlib
import struct

import numpy as np
import pytest
from gymnasium.utils import seeding

from clearance.domains import get_domain
from clearance.domains.lunar_lander.env import LunarLanderSimulator
from clearance.domains.lunar_lander.nuisance import BINS, COMPONENTS, DrawFeed
from clearance.domains.nuisance import NUISANCE_KEY, Steering, TiltProposal
from clearance.errors import DomainError
from clearance.policies import load_controller
from clearance.rollout.engine import RolloutTask, run_inline

H, INITIAL_RANDOM = 400 / 30, 1000.0
PAPER = get_domain("lunar-lander").resolve_conditions(get_domain("lunar-lander").presets()["paper"])


def gymnasium_order(env_seed: int, wind: bool, steps: int) -> dict:
    """What Gymnasium's lunar_lander.py draws from ``seeding.np_random(env_seed)``, by role."""
    g, _ = seeding.np_random(env_seed)
    out = {"terrain": g.uniform(0, H / 2, size=(12,)),
           "initial_push": [g.uniform(-INITIAL_RANDOM, INITIAL_RANDOM) for _ in range(2)],
           "wind_phase": [g.integers(-9999, 9999) for _ in range(2)] if wind else []}
    out["dispersion"] = [g.uniform(-1.0, 1.0) for _ in range(2 * steps)]
    return out


def steered_run(sim, conditions, env_seed, steering, policy):
    sim.steer(steering)
    obs = sim.start(conditions, env_seed, np.random.default_rng(3))
    done = False
    while not done:
        obs, done = sim.step(policy(obs))
    return sim.outcome()


@pytest.mark.parametrize("wind", [False, True])
def test_the_feed_hands_out_gymnasiums_own_draws_by_role(wind):
    env_seed = 123456789
    conditions = {**PAPER.sample(np.random.default_rng(0)), "enable_wind": wind}
    sim = LunarLanderSimulator()
    heuristic = get_domain("lunar-lander").builtin_controllers()["heuristic"]()
    policy = lambda o: heuristic.act(o[None])[0]  # noqa: E731
    out = steered_run(sim, conditions, env_seed, Steering(TiltProposal.untilted(BINS), moved=False), policy)
    feed = sim._feed
    want = gymnasium_order(env_seed, wind, out.length + 1)  # reset ends with a step of its own
    np.testing.assert_array_equal(feed.reset_draws["terrain"][0], want["terrain"])
    assert feed.reset_draws["initial_push"] == want["initial_push"]
    assert feed.reset_draws["wind_phase"] == want["wind_phase"]
    digest = hashlib.sha256(b"".join(struct.pack("<d", u) for u in want["dispersion"])).hexdigest()[:32]
    assert out.extra[NUISANCE_KEY]["draws"] == 2 * (out.length + 1) and out.extra[NUISANCE_KEY]["digest"] == digest
    # And Gymnasium's own env, reset plainly with that seed, built the same world from them.
    plain = LunarLanderSimulator()
    plain.start(conditions, env_seed, np.random.default_rng(3))
    if wind:
        assert [plain.env.wind_idx - 1, plain.env.torque_idx - 1] == want["wind_phase"]  # reset stepped once
    assert plain.env.helipad_y == sim.env.helipad_y
    np.testing.assert_array_equal(np.array(plain.env.sky_polys), np.array(sim.env.sky_polys[:len(plain.env.sky_polys)]))


def test_a_draw_gymnasium_would_make_in_another_order_is_refused():
    feed = DrawFeed(seeding.np_random(1)[0], Steering(TiltProposal.untilted(BINS), moved=True))
    with pytest.raises(DomainError, match="np_random.normal"):
        feed.normal(0.0, 1.0)
    with pytest.raises(DomainError, match="uniform"):
        feed.uniform(0.0, 2.0)


def test_unmoved_and_untilted_steering_leave_every_row_bit_for_bit_plain():
    domain = get_domain("lunar-lander")
    controller = load_controller("demo:bc-expert2-ppo-250k", domain).controller
    task = RolloutTask(domain, controller, PAPER, domain.default_spec(), master_seed=11, batch_size=4)
    plain = run_inline(task, range(6))
    task.steering = {i: Steering(TiltProposal.untilted(BINS), moved=i % 2 == 0) for i in range(6)}
    steered = run_inline(task, range(6))
    for a, b in zip(plain, steered):
        assert (a.record, a.reward, a.length, a.end_reason, a.flags) == (b.record, b.reward, b.length, b.end_reason,
                                                                         b.flags)
        assert NUISANCE_KEY not in a.extra and b.extra[NUISANCE_KEY]["draws"] == 2 * (b.length + 1)
    tilted = tuple(tuple(-0.9 for _ in range(BINS.count)) for _ in range(BINS.dims))
    task.steering = {i: Steering(TiltProposal("dispersion", BINS.name, tilted), moved=True) for i in range(6)}
    moved = run_inline(task, range(6))
    assert all(a.reward != b.reward for a, b in zip(plain, moved))
    assert [r.extra for r in moved] == [r.extra for r in run_inline(task, range(6))]  # reproducible


def test_the_lander_names_its_nuisance():
    domain = get_domain("lunar-lander-discrete")
    assert [c.name for c in domain.nuisance_components] == [c.name for c in COMPONENTS]
    assert [c.name for c in COMPONENTS if c.movable] == ["dispersion"] and domain.nuisance_bins is BINS
    assert BINS.count == 48 and len(set(BINS.labels)) == 48


def test_clearance_domains_says_each_domains_nuisance():
    from tests.cli.helpers import run_json

    code, out = run_json("domains", "lunar-lander")
    assert code == 0
    nuisance = {c["name"]: c for c in out["domains"][0]["nuisance"]}
    assert nuisance["dispersion"]["movable"] and nuisance["sensor_noise"]["stream"] == "noise_rng"
    code, out = run_json("domains", "gym:CartPole-v1")
    assert code == 0 and [c["name"] for c in out["domains"][0]["nuisance"]] == ["env_draws", "obs_noise",
                                                                                 "image_noise"]
    assert not any(c["movable"] for c in out["domains"][0]["nuisance"])


def test_a_steered_rollout_that_errs_keeps_its_draws_so_far():
    class Fails:
        """Acts for five steps, then raises: the row is an error, its path five steps long."""

        def __init__(self):
            self.calls = 0

        def act(self, observations, generators=None):
            self.calls += 1
            if self.calls > 5:
                raise RuntimeError("boom")
            return np.zeros((len(observations), 2))

    domain = get_domain("lunar-lander")
    task = RolloutTask(domain, Fails(), PAPER, domain.default_spec(), master_seed=2, batch_size=1)
    task.steering = {0: Steering(TiltProposal.untilted(BINS), moved=True)}
    (row,) = run_inline(task, [0])
    assert row.errored and row.extra[NUISANCE_KEY]["draws"] == 2 * (5 + 1)
