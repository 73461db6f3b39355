"""RL Zoo's ``env_wrapper``: TimeFeatureWrapper applied as sb3-contrib computes it, transparent
wrappers named, any other refused by name — or imported under ``--trust-model-code``."""

from __future__ import annotations

import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import clearance
from clearance.domains import get_domain
from clearance.errors import ControllerLoadError
from clearance.policies import checkpoint
from clearance.policies.wrappers import TimeFeature
from tests.cli.helpers import assert_one_line_error, run_cli
from tests.requires import requires

pytestmark = requires("torch")
FIX = Path(__file__).resolve().parents[1] / "fixtures" / "checkpoints"
RUN = FIX / "rl-zoo" / "sac" / "Pendulum-v1_1"


def _pendulum(run: Path = RUN, trust: bool = False):
    return checkpoint.build_controller(checkpoint.from_run_folder(run), trust_model_code=trust,
                                      domain=get_domain("gym:Pendulum-v1"))


def _episode_actions(controller, observations: np.ndarray, slot: int = 0) -> np.ndarray:
    controller.reset([slot])
    return np.array([controller.act(o[None].astype(np.float32), None, slots=[slot])[0] for o in observations])


def test_the_time_feature_is_sb3_contribs_over_a_real_episode():
    expected = np.load(RUN / "expected.npz")  # raw observations; SB3's actions on the wrapped ones
    controller = _pendulum()
    assert isinstance(controller, TimeFeature) and controller.max_steps == 200  # Pendulum's registered limit
    np.testing.assert_allclose(_episode_actions(controller, expected["observations"]),
                               expected["actions"].reshape(-1, 1), atol=1e-5, rtol=0)


def test_each_slot_counts_its_own_steps_from_its_reset():
    expected = np.load(RUN / "expected.npz")
    obs, actions = expected["observations"], expected["actions"].reshape(-1, 1)
    controller = _pendulum()
    controller.reset([0])
    for t in range(30):  # slot 0 runs ahead; slot 5 starts at step 10 and restarts at step 20
        np.testing.assert_allclose(controller.act(obs[t][None].astype(np.float32), None, slots=[0]), actions[t:t + 1],
                                   atol=1e-5)
        if t in (10, 20):
            controller.reset([5])
            start = t
        if t >= 10:
            np.testing.assert_allclose(controller.act(obs[t - start][None].astype(np.float32), None, slots=[5]),
                                       actions[t - start:t - start + 1], atol=1e-5)


class _Seen:
    """An inner policy that records what reaches it."""

    observation_dim, action_dim = 9, 1
    observation_layout = (("achieved_goal", 2), ("desired_goal", 2), ("observation", 5))

    def act(self, observations, generators=None):
        self.last = np.array(observations)
        return np.zeros((len(observations), 1))


def test_of_dict_observations_the_feature_ends_the_observation_key():
    inner = _Seen()
    wrapped = TimeFeature(inner, max_steps=50, dtype="float64")
    assert wrapped.observation_layout == (("achieved_goal", 2), ("desired_goal", 2), ("observation", 4))
    wrapped.reset([0])
    row = np.arange(8, dtype=np.float32)[None]
    for t in range(3):
        wrapped.act(row, None, slots=[0])
        assert inner.last[0].tolist() == [0, 1, 2, 3, 4, 5, 6, 7, float(np.float32(1 - t / 50))]  # a policy reads float32


def _run_with(tmp_path: Path, env_wrapper) -> Path:
    run = tmp_path / "Pendulum-v1_1"
    shutil.copytree(RUN, run)
    config = run / "Pendulum-v1" / "config.yml"
    settings = checkpoint.read_yaml(config)
    settings["env_wrapper"] = env_wrapper
    config.write_text(yaml.safe_dump(settings))
    return run


@pytest.mark.parametrize("value", [
    ["stable_baselines3.common.monitor.Monitor", "sb3_contrib.common.wrappers.TimeFeatureWrapper"],
    [{"sb3_contrib.common.wrappers.TimeFeatureWrapper": {"max_steps": 999}}],  # the registered limit wins, as there
])
def test_config_forms_rl_zoo_writes_are_read(tmp_path, value):
    expected = np.load(RUN / "expected.npz")
    np.testing.assert_allclose(_episode_actions(_pendulum(_run_with(tmp_path, value)), expected["observations"]),
                               expected["actions"].reshape(-1, 1), atol=1e-5, rtol=0)


def test_an_unknown_wrapper_is_refused_by_name_never_left_out(tmp_path):
    run = _run_with(tmp_path, "rl_zoo3.wrappers.HistoryWrapper")
    with pytest.raises(ControllerLoadError, match="HistoryWrapper in .*config.yml"):
        _pendulum(run)
    proc = run_cli("validate", "--controller", str(run), "--spec", "example:pendulum")
    assert_one_line_error(proc, 2, "env_wrapper", "rl_zoo3.wrappers.HistoryWrapper", "--trust-model-code")


@pytest.mark.parametrize("value", [{"a": 1, "b": 2}, [3], [{"x.Y": [1]}]])
def test_malformed_env_wrapper_entries_are_refused(tmp_path, value):
    with pytest.raises(ControllerLoadError, match="env_wrapper|keyword arguments"):
        checkpoint.from_run_folder(_run_with(tmp_path, value))


def test_trusted_code_imports_the_wrapper_and_runs_it(tmp_path):
    run = _run_with(tmp_path, [{"tests.policies.user_wrappers.RemainingTime": {"max_steps": 200}}])
    expected = np.load(RUN / "expected.npz")
    np.testing.assert_allclose(_episode_actions(_pendulum(run, trust=True), expected["observations"]),
                               expected["actions"].reshape(-1, 1), atol=1e-5, rtol=0)
    verdict = clearance.validate(str(run), spec="example:pendulum", trust_model_code=True, workers=1,
                                 max_rollouts=3, min_rollouts=3, fixed=True, allow_no_approval=True)
    plain = clearance.validate(str(RUN), spec="example:pendulum", workers=1, max_rollouts=3, min_rollouts=3,
                               fixed=True, allow_no_approval=True)
    assert [r.record["return"] for r in verdict.rollouts] == pytest.approx([r.record["return"] for r in plain.rollouts],
                                                                           abs=1e-3)


@pytest.mark.parametrize(("wrapper", "fragment"), [("SkipFrames", "once per step"), ("DoubleAction", "unchanged")])
def test_a_wrapper_that_acts_on_the_environment_is_refused_when_it_does(tmp_path, wrapper, fragment):
    run = _run_with(tmp_path, [f"tests.policies.user_wrappers.{wrapper}", "sb3_contrib.common.wrappers.TimeFeatureWrapper"])
    controller = _pendulum(run, trust=True)
    controller.reset([0])
    controller.act(np.zeros((1, 3), np.float32), None, slots=[0])
    with pytest.raises(ControllerLoadError, match=fragment):
        controller.act(np.zeros((1, 3), np.float32), None, slots=[0])


def test_a_run_behind_a_time_feature_finds_its_domain():
    from clearance.runs.run_domain import domain_of_source

    assert domain_of_source(str(RUN)) == "gym:Pendulum-v1"  # 4 policy inputs, 3 observed


ZOO_TQC = Path(__file__).resolve().parents[2] / "models" / "zoo" / "tqc" / "Pendulum-v1_1"


def _sb3_loop(model, env_seed: int) -> tuple[float, int]:
    """SB3's own evaluation of one episode: sb3-contrib's TimeFeatureWrapper, predict(deterministic=True)."""
    import gymnasium as gym
    from sb3_contrib.common.wrappers import TimeFeatureWrapper

    env = TimeFeatureWrapper(gym.make("Pendulum-v1"))
    obs, _ = env.reset(seed=env_seed)
    total, steps, done = 0.0, 0, False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, _ = env.step(action)
        total, steps, done = total + float(reward), steps + 1, terminated or truncated
    return total, steps


def test_an_agent_trained_behind_the_time_feature_validates_as_sb3s_own_loop():
    """A TQC agent trained here by rl_zoo3 behind TimeFeatureWrapper (models/zoo, RL Zoo's layout):
    with no code it validates with the feature, row for row SB3's loop on the recorded seeds."""
    sb3_contrib = pytest.importorskip("sb3_contrib")
    from tests.fakes import env_seed_of

    verdict = clearance.validate(str(ZOO_TQC), spec="example:pendulum", workers=1, max_rollouts=5, min_rollouts=5,
                                 fixed=True, allow_no_approval=True, seed=11)
    model = sb3_contrib.TQC.load(ZOO_TQC / "Pendulum-v1.zip", device="cpu")
    for row in verdict.rollouts:
        total, steps = _sb3_loop(model, env_seed_of(11, row.index))
        assert (row.length, row.safe) == (steps, True)
        assert row.record["return"] == pytest.approx(total, abs=1e-3)


def test_the_readme_command_of_the_time_feature_agent():
    from tests.cli.helpers import run_json

    code, payload = run_json("validate", "--controller", str(ZOO_TQC), "--spec", "example:pendulum", "--json")
    assert (code, payload["decision"], payload["successes"], payload["trials"]) == (0, "approve", 58, 58)


class _FrameSkip(gym.Wrapper):
    """RL Zoo's FrameSkip as an env wrapper (the reference): repeat the action, sum the reward."""

    def __init__(self, env, skip):
        super().__init__(env)
        self.skip = skip

    def step(self, action):
        total = 0.0
        for _ in range(self.skip):
            obs, reward, terminated, truncated, info = self.env.step(action)
            total += float(reward)
            if terminated or truncated:
                break
        return obs, total, terminated, truncated, info


def test_frame_skip_decides_every_kth_step_and_holds_the_action_between():
    from clearance.policies.wrappers import ActionRepeat

    class Counter:
        observation_dim, action_dim = 1, 1

        def __init__(self):
            self.seen = []

        def act(self, observations, generators=None):
            self.seen.extend(float(o[0]) for o in observations)
            return np.asarray(observations, dtype=float) * 10

    inner = Counter()
    wrapped = ActionRepeat(inner, 3)
    wrapped.reset([0, 1])
    got = [wrapped.act(np.array([[t], [100 + t]], np.float32), None, slots=[0, 1])[:, 0].tolist() for t in range(7)]
    assert inner.seen == [0, 100, 3, 103, 6, 106]
    assert got[:4] == [[0, 1000], [0, 1000], [0, 1000], [30, 1030]]
    wrapped.reset([1])  # a new rollout in slot 1 decides at once
    assert wrapped.act(np.array([[7], [50]], np.float32), None, slots=[0, 1])[:, 0].tolist() == [60, 500]


def test_an_agent_behind_frame_skip_and_time_feature_runs_as_the_wrapped_env(tmp_path):
    """config.yml [FrameSkip(3), TimeFeatureWrapper] is TimeFeature(FrameSkip(env)) in RL Zoo: the
    controller-side wrappers give the rows the env-side ones give SB3, on the recorded seeds."""
    import sb3_contrib
    from sb3_contrib.common.wrappers import TimeFeatureWrapper

    from tests.fakes import env_seed_of

    run = tmp_path / "Pendulum-v1_1"
    shutil.copytree(ZOO_TQC, run)
    config = run / "Pendulum-v1" / "config.yml"
    settings = checkpoint.read_yaml(config)
    settings["env_wrapper"] = [{"rl_zoo3.wrappers.FrameSkip": {"skip": 3}}, "sb3_contrib.common.wrappers.TimeFeatureWrapper"]
    config.write_text(yaml.safe_dump(settings))
    # With SB3's own forward pass (--trust-model-code) the actions are SB3's to the bit, so the rows
    # show the wrappers alone: they must be the env-side wrappers' exactly.
    verdict = clearance.validate(str(run), spec="example:pendulum", workers=1, max_rollouts=3, min_rollouts=3,
                                 fixed=True, allow_no_approval=True, seed=5, trust_model_code=True)
    model = sb3_contrib.TQC.load(run / "Pendulum-v1.zip", device="cpu")
    for row in verdict.rollouts:
        env = TimeFeatureWrapper(_FrameSkip(gym.make("Pendulum-v1"), 3))
        obs, _ = env.reset(seed=env_seed_of(5, row.index))
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(model.predict(obs, deterministic=True)[0])
            total, done = total + float(reward), terminated or truncated
        assert row.record["return"] == pytest.approx(total, abs=1e-9) and row.length == 200
