"""Checkpoints as users bring them: every SB3 family, RL Zoo folders, VecNormalize, ONNX, stateful.

The fixtures in tests/fixtures/checkpoints were written by SB3 2.9.2 and sb3-contrib 2.9.2
in a side venv (make_checkpoints.py), the ``*-1.6*`` ARS zips by SB3 and sb3-contrib 1.6.2
under gym 0.21 (make_ars_1x.py: the bare ``nn.Linear`` layout of the RL Zoo's published ARS
agents); each ``.expected.npz`` holds SB3's own
``predict(deterministic=True)`` on 1,000 observations.
"""

from __future__ import annotations

import json
import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest

from clearance.domains import get_domain
from clearance.errors import ControllerLoadError
from clearance.policies.loader import load_controller, load_controller_here
from clearance.policies.sb3 import read_sb3_zip
from clearance.policies.vecnormalize import read_statistics
from clearance.policies.wrappers import FrameStack
from tests.cli.helpers import assert_decided, assert_one_line_error, run_cli
from tests.requires import requires

pytestmark = requires("torch")
FIX = Path(__file__).resolve().parents[1] / "fixtures" / "checkpoints"
ZOO = FIX / "rl-zoo" / "ppo" / "LunarLanderContinuous-v3_1"
ENV = "LunarLanderContinuous-v3"
#: The continuous families (the discrete ones, argmax per row, are tests/policies/test_discrete.py's).
FAMILIES = sorted(p.name[: -len(".expected.npz")] for p in FIX.glob("*.expected.npz")
                  if not p.name.startswith("recurrent-ppo") and p.name != "lander.onnx.expected.npz"
                  and "discrete" not in p.name and "dqn" not in p.name and "cnn" not in p.name)


@pytest.fixture(scope="module")
def lander():
    return get_domain("lunar-lander")


@pytest.mark.parametrize("family", FAMILIES)
def test_our_numpy_forward_equals_sb3_predict(family):
    expected = np.load(FIX / f"{family}.expected.npz")
    policy = read_sb3_zip(FIX / f"{family}.zip")
    np.testing.assert_allclose(policy.act(expected["observations"]), expected["actions"], atol=1e-5, rtol=0)


def test_every_family_of_the_issue_has_a_fixture():
    wanted = {"ppo", "a2c", "trpo", "sac", "td3", "ddpg", "tqc", "ars-linear", "ars-mlp", "gsde", "silu", "gelu",
              "elu", "leakyrelu", "tanh", "relu", "sb3-1.0-gym", "squash", "ars-linear-bias", "ars-linear-squash",
              "ars-linear-1.6", "ars-linear-1.6-bias", "ars-mlp-1.6-unsquashed", "sac-dict", "tqc-dict", "ppo-dict"}
    assert all(any(w in f for f in FAMILIES) for w in wanted), sorted(w for w in wanted if not any(w in f for f in FAMILIES))


def test_recurrent_ppo_keeps_its_lstm_state_per_rollout_slot():
    expected = np.load(FIX / "recurrent-ppo.expected.npz")
    policy = read_sb3_zip(FIX / "recurrent-ppo.zip")
    obs, starts, actions = expected["observations"], expected["episode_starts"], expected["actions"]
    n = obs.shape[1]
    for t in range(obs.shape[0]):
        policy.reset([s for s in range(n) if starts[t, s]])
        # Rows in a different order every step: the state must follow the slot, not the row.
        order = np.random.default_rng(t).permutation(n)
        got = policy.act(obs[t][order], None, slots=[int(s) for s in order])
        np.testing.assert_allclose(got, actions[t][order], atol=1e-5, rtol=0)


@pytest.mark.parametrize("zip_name, fragment", [
    ("ppo-discrete.zip", r"Box\(2\) actions \(lunar-lander\), got .ppo-discrete giving Discrete\(4\)"),
    ("ppo-framestack4.zip", "taking 32"),
])
def test_unsupported_zips_are_refused_by_name(lander, zip_name, fragment):
    with pytest.raises(ControllerLoadError, match=fragment):
        load_controller(f"sb3:{FIX / zip_name}", lander)


def test_a_gym_era_zip_is_read_without_gym(lander):
    loaded = load_controller(f"sb3:{FIX / 'ppo-sb3-1.0-gym.zip'}", lander)
    assert loaded.controller.source["sb3_version"] == "1.0"


def test_an_unknown_activation_is_refused_not_guessed(tmp_path):
    import zipfile

    src = FIX / "ppo-silu.zip"
    dst = tmp_path / "mish.zip"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for name in zin.namelist():
            blob = zin.read(name)
            if name == "data":
                blob = blob.replace(b"activation.SiLU", b"activation.Mish")
            zout.writestr(name, blob)
    with pytest.raises(ControllerLoadError, match="Mish"):
        read_sb3_zip(dst)


# -- RL Zoo run folders and VecNormalize ---------------------------------------------


def test_a_zoo_folder_applies_its_statistics_exactly_as_vecnormalize(lander):
    expected = np.load(FIX / "rl-zoo" / "expected.npz")
    loaded = load_controller(str(ZOO), lander)
    assert loaded.options == {"statistics": "vecnormalize.pkl", "env_id": ENV, "forward": "portable-1"}
    np.testing.assert_allclose(loaded.controller.act(expected["observations"]), expected["actions"], atol=1e-5, rtol=0)
    raw = read_sb3_zip(ZOO / f"{ENV}.zip")  # the same zip without its statistics is another controller
    assert np.abs(raw.act(expected["observations"]) - expected["actions"]).max() > 0.1


def test_the_identity_covers_the_statistics(lander, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(ZOO, run)
    before = load_controller(str(run), lander).sha256
    stats = run / ENV / "vecnormalize.pkl"
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from tests.policies.checkpoint_adapters import _Spaces

    norm = VecNormalize.load(str(stats), DummyVecEnv([_Spaces().env]))  # as a user re-saves statistics
    norm.obs_rms.mean = norm.obs_rms.mean + 0.01
    norm.save(str(stats))
    assert load_controller(str(run), lander).sha256 != before
    assert load_controller(f"sb3:{run / (ENV + '.zip')}", lander).sha256 == load_controller(str(run), lander).sha256


def test_a_hostile_statistics_pickle_is_refused_before_it_runs(tmp_path):
    run = tmp_path / "run"
    shutil.copytree(ZOO, run)
    marker = tmp_path / "pwned"

    class Evil:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    (run / ENV / "vecnormalize.pkl").write_bytes(pickle.dumps({"obs_rms": Evil()}))
    proc = run_cli("validate", "--controller", str(run), "--max-rollouts", "2", "--allow-no-approval", "--min-rollouts", "1", "--quiet")
    assert_one_line_error(proc, 2, "a reference to io.open", "--trust-model-code")
    assert not marker.exists()


def test_normalize_without_statistics_is_refused_never_run_raw(tmp_path):
    run = tmp_path / "run"
    shutil.copytree(ZOO, run)
    (run / ENV / "vecnormalize.pkl").unlink()
    proc = run_cli("validate", "--controller", str(run), "--max-rollouts", "2", "--allow-no-approval", "--min-rollouts", "1", "--quiet")
    assert_one_line_error(proc, 2, "vecnormalize.pkl", "raw observations")


def test_vecnormalize_option_names_the_statistics(tmp_path, lander):
    alone = tmp_path / "model.zip"
    shutil.copy(ZOO / f"{ENV}.zip", alone)
    stats = tmp_path / "stats.pkl"
    shutil.copy(ZOO / ENV / "vecnormalize.pkl", stats)
    expected = np.load(FIX / "rl-zoo" / "expected.npz")
    loaded = load_controller(f"sb3:{alone}", lander, vecnormalize=str(stats))
    np.testing.assert_allclose(loaded.controller.act(expected["observations"]), expected["actions"], atol=1e-5)
    assert loaded.describe()["vecnormalize"] == str(stats)
    with pytest.raises(ControllerLoadError, match="existing --vecnormalize"):
        load_controller(f"sb3:{alone}", lander, vecnormalize=str(tmp_path / "missing.pkl"))


def test_statistics_read_restricted_equal_sb3s_own():
    from stable_baselines3.common.vec_env import VecNormalize  # noqa: F401 - pickle.load needs it

    path = ZOO / ENV / "vecnormalize.pkl"
    ours = read_statistics(path)
    theirs = pickle.loads(path.read_bytes())
    np.testing.assert_array_equal(ours.mean, theirs.obs_rms.mean)
    np.testing.assert_array_equal(ours.var, theirs.obs_rms.var)
    assert (ours.epsilon, ours.clip_obs) == (theirs.epsilon, theirs.clip_obs)


def test_config_frame_stack_is_honoured(tmp_path, lander):
    import yaml

    run = tmp_path / "ppo" / f"{ENV}_2"
    (run / ENV).mkdir(parents=True)
    shutil.copy(FIX / "ppo-framestack4.zip", run / f"{ENV}.zip")
    (run / ENV / "config.yml").write_text(yaml.dump({"frame_stack": 4, "normalize": False}))
    loaded = load_controller(str(run), lander)
    assert loaded.options["frame_stack"] == "4"
    assert isinstance(loaded.controller, FrameStack)


def test_frame_stack_matches_vecframestack_semantics():
    seen = []

    class Probe:
        observation_dim, action_dim = 6, 1

        def act(self, x, generators=None):
            seen.append(x.copy())
            return np.zeros((len(x), 1))

    fs = FrameStack(Probe(), 3, 2)
    fs.reset([0, 1])
    fs.act(np.array([[1, 1], [5, 5]], np.float32), slots=[0, 1])
    fs.act(np.array([[6, 6], [2, 2]], np.float32), slots=[1, 0])  # rows swapped: stacks follow slots
    fs.reset([1])
    fs.act(np.array([[3, 3], [7, 7]], np.float32), slots=[0, 1])
    np.testing.assert_array_equal(seen[0], [[0, 0, 0, 0, 1, 1], [0, 0, 0, 0, 5, 5]])
    np.testing.assert_array_equal(seen[1], [[0, 0, 5, 5, 6, 6], [0, 0, 1, 1, 2, 2]])
    np.testing.assert_array_equal(seen[2], [[1, 1, 2, 2, 3, 3], [0, 0, 0, 0, 7, 7]])


# -- campaigns ---------------------------------------------------------------------------


def _validate(controller: str, *extra: str) -> dict:
    proc = run_cli("validate", "--controller", controller, "--conditions", "paper", "--fixed", "--max-rollouts", "40", "--allow-no-approval",
                   "--seed", "5", "--json", *extra, timeout=600)
    assert_decided(proc)
    return json.loads(proc.stdout)


def test_a_zoo_folder_validates_as_sb3s_own_pipeline_on_the_same_seeds():
    ours = _validate(str(ZOO))
    theirs = _validate("tests.policies.checkpoint_adapters:SB3Pipeline")
    assert abs(ours["successes"] - theirs["successes"]) <= 2
    assert ours["mean_reward"] == pytest.approx(theirs["mean_reward"], abs=10)
    assert ours["successes"] >= 30  # it lands: the statistics were applied


def test_onnx_is_the_exported_policy(lander):
    expected = np.load(FIX / "lander.onnx.expected.npz")
    act = load_controller_here(f"onnx:{FIX / 'lander.onnx'}", lander).controller.act
    np.testing.assert_allclose(act(expected["observations"]), expected["actions"], atol=1e-5)
    batch = expected["observations"][:16]
    np.testing.assert_array_equal(act(batch)[3:4], act(batch[3:4]))  # a row does not depend on its batch


def test_an_sb3_model_object_is_a_controller():
    out = _validate("tests.policies.checkpoint_adapters:sb3_model", "--max-rollouts", "12", "--min-rollouts", "12")
    assert out["trials"] == 12 and out["errored_rollouts"] == 0 and out["end_reasons"].get("error") is None


def test_a_controller_failing_every_call_is_a_configuration_error_not_a_reject():
    proc = run_cli("validate", "--controller", "tests.policies.checkpoint_adapters:AlwaysRaises", "--quiet")
    assert_one_line_error(proc, 2, "failed on every call", "model not on this device")


def test_resume_refuses_an_adapter_whose_declared_file_changed(tmp_path):
    model = tmp_path / "policy.onnx"
    shutil.copy(FIX / "lander.onnx", model)
    ledger = tmp_path / "l.sqlite"
    env = {"CLEARANCE_TEST_MODEL_FILE": str(model)}
    args = ["validate", "--controller", "tests.policies.checkpoint_adapters:OnnxAdapter", "--max-rollouts", "10",
            "--min-rollouts", "10", "--allow-no-approval", "--fixed", "--ledger", str(ledger), "--quiet"]
    first = run_cli(*args, env=env)
    assert_decided(first)
    model.write_bytes(model.read_bytes() + b"\0")  # another model file
    proc = run_cli(*args, "--resume", env=env)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr


def test_resume_refuses_an_adapter_that_declares_no_identity(tmp_path):
    ledger = tmp_path / "l.sqlite"
    args = ["validate", "--controller", "tests.policies.user_controllers:Hover", "--max-rollouts", "40", "--allow-no-approval",
            "--fixed", "--ledger", str(ledger), "--quiet"]
    run_cli(*args)
    assert_one_line_error(run_cli(*args, "--resume"), 2, "declares its identity", "CLEARANCE_IDENTITY")


def test_stateful_evidence_is_the_same_row_for_row_whatever_the_batch(lander):
    from clearance.conditions import ConditionDistribution  # noqa: F401 - import check
    from clearance.domains import load_conditions
    from clearance.rollout.engine import RolloutTask, run_inline

    loaded = load_controller("examples.pid_integrator:PIDLander", lander)
    conditions = load_conditions(lander, "paper")

    def rows(batch: int):
        task = RolloutTask(domain=lander, controller=loaded.controller, conditions=conditions,
                           spec=lander.default_spec(), master_seed=3, batch_size=batch)
        return [(r.index, r.safe, r.reward, r.length, r.record) for r in run_inline(task, range(12))]

    assert rows(1) == rows(5) == rows(16)


def test_trusted_evidence_is_the_same_row_for_row_whatever_the_batch(lander, tmp_path):
    """SB3's own loader (``--trust-model-code``) gives each row the same bits in any batch layout:
    torch's forward is not batch-invariant, so it runs one row a call. Before, an honest campaign
    with 2 workers audited FAILED with 2 workers (and clean with 1): rewards differed in the 9th digit."""
    from clearance.domains import load_conditions
    from clearance.rollout.engine import RolloutTask, run_inline

    loaded = load_controller_here(f"sb3:{FIX / 'ppo-tanh.zip'}", lander, trust_model_code=True)
    conditions = load_conditions(lander, "paper")

    def rows(batch: int):
        task = RolloutTask(domain=lander, controller=loaded.controller, conditions=conditions,
                           spec=lander.default_spec(), master_seed=3, batch_size=batch)
        return [(r.index, r.safe, r.reward, r.length, r.record) for r in run_inline(task, range(6))]

    assert rows(1) == rows(4) == rows(6)
    ledger = tmp_path / "t.sqlite"
    source = f"sb3:{FIX / 'ppo-tanh.zip'}"
    proc = run_cli("validate", "--controller", source, "--trust-model-code", "--fixed", "--max-rollouts", "8", "--allow-no-approval",
                   "--ledger", str(ledger), "--workers", "2", "--quiet")
    assert_decided(proc)
    audit = run_cli("audit", str(ledger), "--all", "--trust-model-code", "--controller", source, "--workers", "2")
    assert audit.returncode == 0 and "AUDIT CLEAN" in audit.stdout, audit.stdout + audit.stderr


def test_trusted_loading_reads_gym_era_zips_without_gym():
    proc = run_cli("validate", "--controller", f"sb3:{FIX / 'ppo-sb3-1.0-gym.zip'}", "--trust-model-code",
                   "--max-rollouts", "2", "--allow-no-approval", "--min-rollouts", "1", "--fixed", "--quiet")
    assert_decided(proc)


def test_trusted_loading_failures_are_exit_2(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "sb3_contrib", None)  # a user without the library that saved the zip
    proc = run_cli("validate", "--controller", f"sb3:{FIX / 'tqc-relu.zip'}", "--trust-model-code",
                   "--max-rollouts", "2", "--allow-no-approval", "--min-rollouts", "1", "--quiet")
    assert_one_line_error(proc, 2, "sb3_contrib")
