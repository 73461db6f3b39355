"""Goal-conditioned agents: ``MultiInputPolicy`` on Dict observations, per-key VecNormalize, and
``gym:`` domains with Dict observations (tests/domains/goal_envs.py's GoalPoint-v0, laid out as
Gymnasium-Robotics lays out Fetch). Fixtures written by SB3 2.9.2 in a side venv
(make_checkpoints.py ``build_issue38``)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

import clearance
from clearance.domains import get_domain
from clearance.errors import ControllerLoadError
from clearance.policies import checkpoint
from clearance.policies.loader import load_controller
from clearance.policies.sb3 import read_sb3_zip
from clearance.policies.sb3_trusted import TrustedSB3Controller
from tests.cli.helpers import assert_one_line_error, run_cli
from tests.policies.zip_edits import with_data
from tests.requires import requires

pytestmark = requires("torch")
FIX = Path(__file__).resolve().parents[1] / "fixtures" / "checkpoints"
GOAL = "gym:tests.domains.goal_envs:GoalPoint-v0"
RUN = FIX / "rl-zoo" / "td3" / "GoalPoint-v0_1"
FETCH_LAYOUT = (("achieved_goal", 3), ("desired_goal", 3), ("observation", 10))


@pytest.mark.parametrize("family", ["sac-dict", "tqc-dict", "td3-dict", "ddpg-dict", "ppo-dict"])
def test_a_multi_input_policy_reads_its_keys_in_the_spaces_order(family):
    policy = read_sb3_zip(FIX / f"{family}.zip")
    assert policy.observation_layout == FETCH_LAYOUT  # the env built its dict observation-first; SB3 sorts
    expected = np.load(FIX / f"{family}.expected.npz")
    np.testing.assert_allclose(policy.act(expected["observations"]), expected["actions"], atol=1e-5, rtol=0)


@pytest.mark.parametrize(("run", "normalized"), [("Goal-v0_1", [True] * 16),
                                                  ("Goal-v0_2", [False] * 6 + [True] * 10)])
def test_per_key_vecnormalize_normalizes_the_keys_it_names(run, normalized):
    ck = checkpoint.from_run_folder(FIX / "rl-zoo" / "sac" / run)
    controller = checkpoint.build_controller(ck, trust_model_code=False, domain=None)
    assert (controller.normalized if controller.normalized is not None else np.ones(16, bool)).tolist() == normalized
    expected = np.load(FIX / "rl-zoo" / "sac" / run / "expected.npz")
    np.testing.assert_allclose(controller.act(expected["observations"]), expected["actions"], atol=1e-5, rtol=0)


def _rewrite_space(tmp_path: Path, spaces_text: str) -> Path:
    """sac-dict.zip with its observation space's text replaced (as another library version writes it)."""
    return with_data(FIX / "sac-dict.zip", tmp_path / "edited.zip",
                     lambda data: data["observation_space"].__setitem__("spaces", spaces_text))


def test_a_gym_era_dict_space_is_read_in_its_stored_order(tmp_path):
    text = ("OrderedDict([('achieved_goal', Box([-inf -inf -inf], [inf inf inf], (3,), float32)), "
            "('desired_goal', Box(-inf, inf, (3,), float32)), ('observation', Box(-inf, inf, (10,), float32))])")
    assert read_sb3_zip(_rewrite_space(tmp_path, text)).observation_layout == FETCH_LAYOUT


@pytest.mark.parametrize(("text", "fragment"), [
    ("{'achieved_goal': Discrete(3), 'desired_goal': Box(-inf, inf, (3,), float64)}", "Discrete under 'achieved_goal'"),
    ("{'image': Box(0, 255, (64, 64, 3), uint8), 'state': Box(-inf, inf, (10,), float64)}", "image"),
    ("nothing readable", "keys of the Dict observation space"),
])
def test_dict_spaces_it_cannot_read_are_refused_by_name(tmp_path, text, fragment):
    with pytest.raises(ControllerLoadError, match=fragment):
        read_sb3_zip(_rewrite_space(tmp_path, text))


def test_a_dict_domain_flattens_by_the_space_and_names_components_by_key():
    domain = get_domain(GOAL)
    assert domain.observation_layout == (("achieved_goal", 2), ("desired_goal", 2), ("observation", 4))
    assert {"obs.desired_goal.1.final", "obs.observation.3.tail_max_abs", "info.is_success.final"} \
        <= set(domain.outcome_quantities)
    assert "obs_noise.desired_goal" in domain.parameter_ranges()
    from clearance.domains.probed import load_here

    sim = load_here(GOAL).make_simulator()
    conditions = {"obs_noise": 0.0, "action_gain": 1.0, "action_bias": 0.0, "action_delay": 0.0}
    seen = sim.start(conditions, 7, np.random.default_rng(0))
    goal = sim.env.unwrapped.goal
    np.testing.assert_array_equal(seen[2:4], goal.astype(np.float32))  # desired_goal, though built second
    noisy = sim.start({**conditions, "obs_noise.desired_goal": 0.5}, 7, np.random.default_rng(0))
    assert np.array_equal(noisy[[0, 1, 4, 5, 6, 7]], seen[[0, 1, 4, 5, 6, 7]]) and not np.array_equal(noisy[2:4], seen[2:4])


def test_the_goal_spec_approves_an_agent_that_reaches_and_rejects_one_that_does_not():
    reaches = clearance.validate("tests.domains.goal_envs:pd_controller", domain=GOAL, spec="example:goal_reaching",
                                 workers=1)
    still = clearance.validate("tests.domains.goal_envs:still", domain=GOAL, spec="example:goal_reaching", workers=1)
    assert (reaches.decision, reaches.successes, reaches.trials) == ("approve", 58, 58)
    assert (still.decision, still.successes) == ("reject", 0)


def test_an_rl_zoo_goal_run_validates_with_no_code_and_needs_its_statistics(tmp_path):
    # args.yml names the env and the package that registers it: no --domain.
    verdict = clearance.validate(str(RUN), spec="example:goal_reaching", workers=1, max_rollouts=40,
                                 allow_no_approval=True, fixed=True)
    assert verdict.successes == 40 and verdict.result.domain == GOAL
    bare = tmp_path / "GoalPoint-v0.zip"  # the same weights without vecnormalize.pkl: another controller
    shutil.copy(RUN / "GoalPoint-v0.zip", bare)
    raw = clearance.validate(f"sb3:{bare}", domain=GOAL, spec="example:goal_reaching", workers=1, max_rollouts=40,
                             allow_no_approval=True, fixed=True)
    assert raw.successes <= 10


def test_our_rows_are_sb3s_predict_loop_on_the_same_seeds():
    kw = dict(spec="example:goal_reaching", workers=1, max_rollouts=12, fixed=True, allow_no_approval=True, seed=3)
    ours = clearance.validate(str(RUN), **kw)
    theirs = clearance.validate(str(RUN), trust_model_code=True, **kw)
    for a, b in zip(ours.rollouts, theirs.rollouts, strict=True):
        assert (a.safe, a.record["length"]) == (b.safe, b.record["length"])
        assert a.record["return"] == pytest.approx(b.record["return"], abs=1e-4)


def test_a_policy_of_other_keys_is_refused_with_one_line(tmp_path):
    proc = run_cli("validate", "--controller", f"sb3:{FIX / 'sac-dict.zip'}", "--domain", GOAL,
                   "--spec", "example:goal_reaching")
    assert_one_line_error(proc, 2, "8-dimensional observations", "taking 16")
    with pytest.raises(ControllerLoadError, match="lunar-lander|8-dimensional"):
        load_controller(f"sb3:{FIX / 'sac-dict.zip'}", get_domain("lunar-lander"))


def test_a_dict_policy_is_refused_on_a_vector_domain_of_the_same_size():
    policy = read_sb3_zip(FIX / "td3-goalpoint.zip")
    from clearance.policies.loader import check_layout

    vector = type("Vector", (), {"name": "vector-8", "observation_dim": 8, "observation_layout": None})()
    with pytest.raises(ControllerLoadError, match="a vector of 8"):
        check_layout("td3-goalpoint", policy, vector)


def test_sb3s_own_loader_reads_dict_observations():
    model = TrustedSB3Controller(FIX / "sac-dict.zip")
    expected = np.load(FIX / "sac-dict.expected.npz")
    np.testing.assert_allclose(model.act(expected["observations"][:40]), expected["actions"][:40], atol=1e-5, rtol=0)


ZOO_HER = Path(__file__).resolve().parents[2] / "models" / "zoo" / "tqc" / "GoalPoint-v0_1"


def test_a_her_agent_trained_here_validates_with_no_code_as_sb3s_own_loop():
    """TQC + HER trained by rl_zoo3 on GoalPoint (MultiInputPolicy, per-key VecNormalize): it reaches
    its goals, and its rows are SB3's loop (VecNormalize.normalize_obs, predict) on the recorded seeds."""
    import gymnasium as gym
    import sb3_contrib
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from tests.domains import goal_envs
    from tests.fakes import env_seed_of

    verdict = clearance.validate(str(ZOO_HER), spec="example:goal_reaching", workers=1, max_rollouts=8, min_rollouts=8,
                                 fixed=True, allow_no_approval=True, seed=4)
    model = sb3_contrib.TQC.load(ZOO_HER / "GoalPoint-v0.zip", device="cpu",
                                 custom_objects={"replay_buffer_class": None, "replay_buffer_kwargs": {}, "buffer_size": 1})
    norm = VecNormalize.load(str(ZOO_HER / "GoalPoint-v0" / "vecnormalize.pkl"), DummyVecEnv([goal_envs.GoalPoint]))
    norm.training = False
    for row in verdict.rollouts:
        env = gym.make("GoalPoint-v0")
        obs, _ = env.reset(seed=env_seed_of(4, row.index))
        total, steps, done = 0.0, 0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(model.predict(norm.normalize_obs(obs), deterministic=True)[0])
            total, steps, done = total + float(reward), steps + 1, terminated or truncated
        assert (row.safe, row.length, row.record["return"]) == (True, steps, pytest.approx(total))
    trusted = clearance.validate(str(ZOO_HER), spec="example:goal_reaching", workers=1, max_rollouts=2, min_rollouts=2,
                                 fixed=True, allow_no_approval=True, seed=4, trust_model_code=True)
    assert [r.length for r in trusted.rollouts] == [r.length for r in verdict.rollouts[:2]]


def test_a_recurrent_multi_input_policy_keeps_its_state_per_slot():
    expected = np.load(FIX / "recurrent-ppo-dict.expected.npz")
    policy = read_sb3_zip(FIX / "recurrent-ppo-dict.zip")
    assert policy.observation_layout == FETCH_LAYOUT
    obs, starts, actions = expected["observations"], expected["episode_starts"], expected["actions"]
    for t in range(obs.shape[0]):
        policy.reset([s for s in range(obs.shape[1]) if starts[t, s]])
        order = np.random.default_rng(t).permutation(obs.shape[1])  # rows in another order every step
        got = policy.act(obs[t][order], None, slots=[int(s) for s in order])
        np.testing.assert_allclose(got, actions[t][order], atol=1e-5, rtol=0)
