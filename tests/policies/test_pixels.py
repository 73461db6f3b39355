"""Pixel policies: SB3's NatureCNN read without unpickling, in the portable forward pass.

Fixtures written by SB3 2.9.2 in a side venv (make_checkpoints.py ``build_cnn``): PPO with a
shared and with separate extractors on channel-last images (SB3 transposes them), DQN on
channel-first ones, and a frame stack of grayscale frames replayed through SB3's own
VecFrameStack and VecTransposeImage; each with SB3's ``predict`` one image at a time."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

import clearance
from clearance.errors import ControllerLoadError
from clearance.policies import checkpoint
from clearance.policies.cnn import CNNPolicy
from clearance.policies.sb3 import read_sb3_zip
from tests.requires import requires

pytestmark = requires("torch")
FIX = Path(__file__).resolve().parents[1] / "fixtures" / "checkpoints"


def _policy(family: str) -> tuple[CNNPolicy, np.ndarray, np.ndarray]:
    expected = np.load(FIX / f"{family}.expected.npz")
    policy = read_sb3_zip(FIX / f"{family}.zip")
    policy.read_as(tuple(expected["shape"]))
    return policy, expected["images"].reshape(len(expected["images"]), -1).astype(np.float32), expected["actions"]


@pytest.mark.parametrize("family", ["ppo-cnn", "ppo-cnn-separate"])
def test_a_cnn_policy_is_sb3s_predict(family):
    policy, images, actions = _policy(family)
    assert isinstance(policy, CNNPolicy) and policy.image_shape[0] == 3  # channel-last images, read transposed
    np.testing.assert_allclose(policy.act(images), actions, atol=1e-5, rtol=0)
    assert np.abs(actions).max() > 1e-2  # the fixture's actions are not all zero


def test_a_dqn_on_channel_first_frames_takes_sb3s_actions():
    policy, images, actions = _policy("dqn-cnn")
    assert np.array_equal(policy.act(images)[:, 0], actions[:, 0])


def test_a_row_is_bitwise_the_same_alone_and_in_any_batch():
    policy, images, _ = _policy("ppo-cnn")
    batch = policy.act(images)
    alone = np.concatenate([policy.act(images[i:i + 1]) for i in range(len(images))])
    shuffled = policy.act(images[::-1])[::-1]
    assert np.array_equal(batch, alone) and np.array_equal(batch, shuffled)


class _Frames:
    """A domain's description of grayscale 48×48 frames (what build_controller reads)."""

    observation_shape = (48, 48, 1)
    observation_dim = 48 * 48
    observation_layout = None


def test_a_frame_stack_of_images_is_stacked_on_the_channel_axis_as_vecframestack(tmp_path):
    run = tmp_path / "Frames-v0_1"
    (run / "Frames-v0").mkdir(parents=True)
    shutil.copy(FIX / "ppo-cnn-framestack4.zip", run / "Frames-v0.zip")
    (run / "Frames-v0" / "config.yml").write_text(yaml.safe_dump({"frame_stack": 4, "policy": "CnnPolicy"}))
    controller = checkpoint.build_controller(checkpoint.from_run_folder(run), trust_model_code=False, domain=_Frames())
    expected = np.load(FIX / "ppo-cnn-framestack4.expected.npz")
    frames = expected["frames"].reshape(len(expected["frames"]), -1).astype(np.float32)
    controller.reset([0])
    got = np.concatenate([controller.act(frame[None], None, slots=[0]) for frame in frames[:-1]])
    np.testing.assert_allclose(got, expected["actions"].reshape(len(got), -1), atol=1e-5, rtol=0)


def test_an_image_shape_the_policy_cannot_read_is_refused():
    policy = read_sb3_zip(FIX / "ppo-cnn.zip")
    with pytest.raises(ControllerLoadError, match="stacks and transposes"):
        policy.read_as((96, 96, 3))


def test_a_custom_feature_extractor_is_refused_by_name(tmp_path):
    from tests.policies.zip_edits import with_data

    out = with_data(FIX / "ppo-cnn.zip", tmp_path / "custom.zip", lambda data: data["policy_kwargs"].__setitem__(
        "features_extractor_class", "<class 'mypkg.nets.ResNet'>"))
    with pytest.raises(ControllerLoadError, match="NatureCNN|feature extractor"):
        read_sb3_zip(out)


@pytest.fixture(scope="module")
def car_racing_model(tmp_path_factory):
    """A PPO CnnPolicy made by SB3 for CarRacing-v3's own spaces (untrained: weights scaled up so it steers)."""
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO

    env = gym.make("CarRacing-v3")
    model = PPO("CnnPolicy", env, policy_kwargs=dict(features_extractor_kwargs=dict(features_dim=32)), seed=1,
                device="cpu")
    with torch.no_grad():
        for p in model.policy.parameters():
            p.mul_(3.0)
    path = tmp_path_factory.mktemp("car") / "ppo-car.zip"
    model.save(path)
    return path, model


def test_on_car_racing_our_rows_are_sb3s_predict_loop(car_racing_model, tmp_path):
    import gymnasium as gym

    from tests.fakes import env_seed_of

    path, model = car_racing_model
    conditions = tmp_path / "short.toml"
    conditions.write_text('[conditions]\n"make.max_episode_steps" = 60\n')
    spec = tmp_path / "spec.toml"
    spec.write_text('name = "positive"\n[[constraint]]\nname = "progress"\nquantity = "return"\nmin = 0.0\n')
    verdict = clearance.validate(f"sb3:{path}", domain="gym:CarRacing-v3", spec=spec, conditions=conditions, workers=1,
                                 max_rollouts=2, min_rollouts=2, fixed=True, allow_no_approval=True, seed=3)
    for row in verdict.rollouts:
        env = gym.make("CarRacing-v3", max_episode_steps=60)
        obs, _ = env.reset(seed=env_seed_of(3, row.index))
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(model.predict(obs, deterministic=True)[0])
            total, done = total + float(reward), terminated or truncated
        assert row.record["return"] == pytest.approx(total, abs=1e-6)
    assert not any(k.startswith("obs.") for k in verdict.rollouts[0].record)  # no per-pixel quantities


def test_camera_perturbations_change_what_the_controller_sees_in_whole_pixel_levels():
    from clearance.domains.probed import load_here

    sim = load_here("gym:CarRacing-v3").make_simulator()
    nominal = {"obs_noise": 0.0, "action_gain": 1.0, "action_bias": 0.0, "action_delay": 0.0}
    clean = sim.start(nominal, 5, np.random.default_rng(0))
    dark = sim.start({**nominal, "image_brightness": 0.5, "image_noise": 4.0}, 5, np.random.default_rng(0))
    assert np.array_equal(dark, np.rint(dark)) and dark.min() >= 0 and dark.max() <= 255
    assert abs(float(dark.mean()) - 0.5 * float(clean.mean())) < 2.0
    sim.close()


def test_sb3s_own_loader_sees_the_same_images():
    from clearance.policies.sb3_trusted import TrustedSB3Controller

    expected = np.load(FIX / "ppo-cnn.expected.npz")
    model = TrustedSB3Controller(FIX / "ppo-cnn.zip")
    model.read_as(tuple(expected["shape"]))  # channel-last rows: stacked and transposed as SB3's wrappers do
    rows = expected["images"].reshape(len(expected["images"]), -1).astype(np.float32)
    np.testing.assert_allclose(model.act(rows), expected["actions"], atol=1e-5, rtol=0)


ZOO_PIXELS = Path(__file__).resolve().parents[2] / "models" / "zoo" / "ppo" / "GoalPixels-v0_1"


def test_a_cnn_agent_trained_here_validates_with_no_code_as_sb3s_own_loop():
    """PPO CnnPolicy trained by rl_zoo3 on the suite's pixel goal task (36 × 36 grey frames, channel-last:
    SB3 transposes them): with no code its rows are SB3's predict loop on the recorded seeds."""
    import gymnasium as gym
    from stable_baselines3 import PPO

    from tests.domains import goal_envs  # noqa: F401 - registers GoalPixels-v0
    from tests.fakes import env_seed_of

    verdict = clearance.validate(str(ZOO_PIXELS), spec="example:goal_reaching", workers=1, max_rollouts=12,
                                 min_rollouts=12, fixed=True, allow_no_approval=True, seed=8)
    model = PPO.load(ZOO_PIXELS / "GoalPixels-v0.zip", device="cpu")
    for row in verdict.rollouts:
        env = gym.make("GoalPixels-v0")
        obs, _ = env.reset(seed=env_seed_of(8, row.index))
        steps, done, info = 0, False, {}
        while not done:
            obs, _, terminated, truncated, info = env.step(model.predict(obs, deterministic=True)[0])
            steps, done = steps + 1, terminated or truncated
        assert (row.length, row.safe) == (steps, info["is_success"] == 1.0)
    assert sum(r.safe for r in verdict.rollouts) >= 8  # it reaches most goals (26 of the first 30)
