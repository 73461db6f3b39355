import json
import re
import zipfile

import numpy as np
import pytest

from clearance.domains import get_domain
from clearance.errors import ControllerLoadError
from clearance.policies import load_controller, load_exported
from clearance.policies.isolation import ControllerRef
from clearance.policies.isolation.process import ControllerProcess
from clearance.policies.loader import load_controller_here
from clearance.policies.sb3 import read_sb3_zip
from clearance.rollout.seeds import rollout_seeds
from tests.cli.helpers import assert_decided
from tests.requires import requires

pytestmark = requires("stable_baselines3")


@pytest.fixture(scope="module")
def tiny_models(tmp_path_factory):
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO, SAC, TD3

    d = tmp_path_factory.mktemp("models")
    env = gym.make("LunarLander-v3", continuous=True)
    paths = {}
    ppo = PPO("MlpPolicy", env, n_steps=64, batch_size=32, seed=0, device="cpu")
    ppo.learn(64)
    ppo.save(d / "ppo.zip")
    paths["ppo"] = (d / "ppo.zip", PPO)
    relu = PPO("MlpPolicy", env, n_steps=64, batch_size=32, seed=0, device="cpu",
               policy_kwargs={"activation_fn": torch.nn.ReLU, "net_arch": {"pi": [32, 16], "vf": [8]}})
    relu.save(d / "ppo_relu.zip")
    paths["ppo_relu"] = (d / "ppo_relu.zip", PPO)
    sac = SAC("MlpPolicy", env, learning_starts=10, seed=0, device="cpu", policy_kwargs={"net_arch": [32, 32]})
    sac.learn(64)
    sac.save(d / "sac.zip")
    paths["sac"] = (d / "sac.zip", SAC)
    td3 = TD3("MlpPolicy", env, learning_starts=10, seed=0, device="cpu", policy_kwargs={"net_arch": [16]})
    td3.save(d / "td3.zip")
    paths["td3"] = (d / "td3.zip", TD3)
    return paths


@pytest.mark.parametrize("which", ["ppo", "ppo_relu", "sac", "td3"])
def test_numpy_actions_equal_sb3_predict(tiny_models, which, tmp_path):
    path, algo = tiny_models[which]
    model = algo.load(path, device="cpu")
    obs = np.random.default_rng(0).normal(size=(256, 8)).astype(np.float32) * 2
    ref, _ = model.predict(obs, deterministic=True)
    policy = read_sb3_zip(path)
    np.testing.assert_allclose(policy.act(obs), ref, atol=1e-5)
    # and through the exported format on disk (no pickle anywhere)
    policy.save(tmp_path / "exp")
    np.testing.assert_allclose(load_exported(tmp_path / "exp").act(obs), ref, atol=1e-5)


def test_export_cli_and_load_as_controller(tiny_models, tmp_path):
    from tests.cli.helpers import assert_matches_output_schema, run_json

    code, out = run_json("export", str(tiny_models["ppo"][0]), str(tmp_path / "ppo-x"), "--name", "PPO-X")
    assert_matches_output_schema(out)
    assert code == 0 and out["algorithm"] == "ppo/a2c"
    loaded = load_controller(str(tmp_path / "ppo-x"), get_domain())
    assert loaded.name == "PPO-X" and loaded.kind == "exported" and len(loaded.sha256) == 64
    with np.load(tmp_path / "ppo-x" / "policy.npz", allow_pickle=False) as z:
        assert all(z[k].dtype == np.float32 for k in z.files)


def test_sb3_spec_loads_without_unpickling(tiny_models):
    loaded = load_controller("sb3:" + str(tiny_models["sac"][0]), get_domain())
    assert loaded.kind == "sb3" and loaded.controller.output == "tanh_scale"


def test_builtin_and_module_controllers():
    d = get_domain()
    a = load_controller("tuned-heuristic", d)
    b = load_controller("heuristic", d)
    assert a.sha256 != b.sha256
    m = load_controller("tests.policies.user_controllers:steady", d)
    assert m.kind == "module"
    # User code is probed in a child; the deciding process holds only a reference to it.
    assert isinstance(m.controller, ControllerRef) and m.controller.source == "tests.policies.user_controllers:steady"
    here = load_controller_here("tests.policies.user_controllers:steady", d)
    assert here.sha256 == m.sha256 and here.name == m.name
    process = ControllerProcess(m.controller, d, 3)  # where a worker runs it: a process of its own
    for slot in range(3):
        assert process.begin(slot, rollout_seeds(1, slot).controller_rng) is None
    actions, failures = process.act(np.zeros((3, 8), np.float32), [0, 1, 2])
    process.close()
    assert failures == {} and np.array_equal(actions, np.zeros((3, 2)))
    c = load_controller_here("tests.policies.user_controllers:Hover", d)
    assert c.controller.act(np.zeros((2, 8))).shape == (2, 2)


@pytest.mark.parametrize(("spec", "message"), [
    ("no-such-controller", "expected a built-in controller among"),
    ("sb3:/nonexistent/model.zip", "expected an existing SB3 model file"),
    ("nosuchmodule_xyz:fn", "expected an importable controller module"),
    ("tests.policies.user_controllers:missing", "expected a callable 'missing'"),
    ("tests.policies.user_controllers:WrongSize", "expected a controller for 8-dimensional observations"),
])
def test_bad_controller_specs(spec, message):
    with pytest.raises(ControllerLoadError, match=re.escape(message)):
        load_controller(spec, get_domain())


def test_bad_model_files(tmp_path, tiny_models):
    empty = tmp_path / "empty.zip"
    empty.write_bytes(b"")
    with pytest.raises(ControllerLoadError, match="expected a SB3 model zip"):
        read_sb3_zip(empty)
    data = tiny_models["ppo"][0].read_bytes()
    trunc = tmp_path / "trunc.zip"
    trunc.write_bytes(data[: len(data) // 2])
    with pytest.raises(ControllerLoadError, match="expected a SB3"):
        read_sb3_zip(trunc)
    wrong = tmp_path / "wrong.zip"
    with zipfile.ZipFile(wrong, "w") as z:
        z.writestr("hello.txt", "hi")
    with pytest.raises(ControllerLoadError, match="expected a SB3 zip with data and policy.pth"):
        read_sb3_zip(wrong)


def test_exported_format_errors(tmp_path, tiny_models):
    read_sb3_zip(tiny_models["ppo"][0]).save(tmp_path / "p")
    meta = json.loads((tmp_path / "p" / "policy.json").read_text())
    meta["format"] = "other"
    (tmp_path / "p" / "policy.json").write_text(json.dumps(meta))
    with pytest.raises(ControllerLoadError, match="expected policy.json of format 'clearance-mlp'"):
        load_exported(tmp_path / "p")
    (tmp_path / "q").mkdir()
    (tmp_path / "q" / "policy.json").write_text("{}")
    with pytest.raises(ControllerLoadError, match="without policy.npz"):
        load_controller(str(tmp_path / "q"), get_domain())


def test_mlp_rows_are_bitwise_independent_of_their_batch():
    """The evidence guarantee for neural controllers: a row's action never depends on which
    other rows share its batch, nor on how many (BLAS would change kernels by shape)."""
    from clearance.policies.mlp import MLPPolicy

    rng = np.random.default_rng(3)
    for sizes in ([8, 64, 64, 2], [8, 400, 300, 2]):
        layers = [(rng.normal(size=(o, i)).astype(np.float32), rng.normal(size=o).astype(np.float32), "tanh")
                  for i, o in zip(sizes[:-1], sizes[1:])]
        policy = MLPPolicy(layers, "clip", np.full(2, -1.0), np.full(2, 1.0))
        obs = rng.normal(size=(33, 8)).astype(np.float32)
        full = policy.act(obs)
        for start, stop in ((0, 1), (5, 21), (17, 33), (0, 16), (3, 4)):
            assert np.array_equal(policy.act(obs[start:stop]), full[start:stop])
        shuffled = rng.permutation(33)
        assert np.array_equal(policy.act(obs[shuffled]), full[shuffled])


@pytest.mark.parametrize("bad", [
    {"weight": np.array([["a", "b"]] * 2)},
    {"weight": np.ones((2, 8)) * (1 + 1j)},
    {"weight": np.full((2, 8), np.nan)},
])
def test_mlp_refuses_non_real_weights(bad):
    from clearance.errors import ControllerLoadError
    from clearance.policies.mlp import MLPPolicy

    with pytest.raises(ControllerLoadError, match="expected finite real numbers in layer 0 weight"):
        MLPPolicy([(bad["weight"], np.zeros(2), "tanh")], "clip", np.full(2, -1.0), np.full(2, 1.0))


@pytest.mark.parametrize(("low", "high"), [([1.0, 1.0], [-1.0, -1.0]), (["a", "b"], [1, 1]), ([np.inf, 0], [1, 1])])
def test_mlp_refuses_bad_action_bounds(low, high):
    from clearance.errors import ControllerLoadError
    from clearance.policies.mlp import MLPPolicy

    with pytest.raises(ControllerLoadError, match="expected"):
        MLPPolicy([(np.ones((2, 8)), np.zeros(2), "tanh")], "clip", low, high)


@pytest.mark.slow
def test_a_torch_controller_runs_in_two_workers_with_one_thread_each(tmp_path):
    """Issue 12 item 5: workers never inherit a started torch pool (the parent never loads user
    code) and each uses one thread."""
    import json
    import re
    import time

    from tests.cli.helpers import run_cli

    t0 = time.monotonic()
    proc = run_cli("validate", "--controller", "tests.policies.torch_controllers:TorchActor", "--fixed", "--json",
                   "--max-rollouts", "24", "--allow-no-approval", "--min-rollouts", "10", "--workers", "2",
                   "--stall-timeout", "60", env={"CLEARANCE_TEST_THREADS": "1"}, timeout=180)
    assert_decided(proc)
    assert json.loads(proc.stdout)["rollouts_computed"] == 24, proc.stderr
    assert time.monotonic() - t0 < 120
    assert set(re.findall(r"torch threads (\d+)", proc.stderr)) == {"1"}


def test_a_predict_object_is_called_one_observation_at_a_time():
    """A predict-object whose answer depends on its batch (as a torch forward's last bits can)
    gives each row the same action in any batch: it is called with one observation a call."""
    import numpy as np

    from clearance.policies.formats import PredictController

    class BatchDependent:
        calls: list[int] = []

        def predict(self, observation, deterministic=True):
            self.calls.append(len(observation))
            return np.tile(observation.mean(axis=0)[:2], (len(observation), 1)), None

    model = BatchDependent()
    obs = np.random.default_rng(0).normal(size=(5, 8)).astype(np.float32)
    together = PredictController(model).act(obs)
    alone = np.concatenate([PredictController(model).act(obs[i:i + 1]) for i in range(5)])
    assert together.tobytes() == alone.tobytes() and together.shape == (5, 2)
    assert set(model.calls) == {1}
