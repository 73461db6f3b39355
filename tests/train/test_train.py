import json
import re
from pathlib import Path

import numpy as np
import pytest

from clearance.errors import InvalidInputError
from clearance.train.steps import format_steps, parse_steps
from tests.cli.helpers import assert_one_line_error, run_cli
from tests.requires import requires

pytestmark = requires("stable_baselines3")
REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(("text", "value"), [("10M", 10_000_000), ("2.5e6", 2_500_000), ("500k", 500_000),
                                             ("1000", 1000), ("1_000_000", 1_000_000), ("0.5M", 500_000)])
def test_parse_steps(text, value):
    assert parse_steps(text) == value


@pytest.mark.parametrize("text", ["ten", "-5", "0", "1.5", "10X", "", "1e-3"])
def test_parse_steps_rejects(text):
    with pytest.raises(InvalidInputError, match="expected"):
        parse_steps(text)


def test_format_steps():
    assert [format_steps(n) for n in (1_000_000, 10_000_000, 1_500_000, 20_000, 999)] == ["1M", "10M", "1.5M", "20k", "999"]


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_tiny_run_writes_loadable_checkpoints_and_resumes(tmp_path, algo):
    from stable_baselines3 import PPO, SAC

    from clearance.domains import get_domain
    from clearance.policies import load_controller
    from clearance.policies.base import sha256_file
    from clearance.train.runner import TrainConfig, train

    out = tmp_path / "zoo"
    # SAC takes a gradient step per environment step after learning_starts: half PPO's horizon.
    steps = 1024 if algo == "ppo" else 512
    hp = {"n_steps": 256} if algo == "ppo" else {"learning_starts": 200, "buffer_size": 10_000}
    cfg = TrainConfig(algo=algo, timesteps=steps, checkpoint_every=steps, conditions="paper", seed=3, out=out,
                      n_envs=2, hyperparameters=hp, snapshot_every=10**9)
    manifest = train(cfg, show_progress=False)
    first = manifest["runs"][algo]["checkpoints"][0]
    assert first["name"] == f"{algo.upper()}-{'1.024k' if steps == 1024 else '512'}" or first["timesteps"] >= steps
    # resume with a longer horizon: the step count continues from the checkpoint
    cfg2 = TrainConfig(algo=algo, timesteps=2 * steps, checkpoint_every=steps, conditions="paper", seed=3, out=out,
                       n_envs=2, hyperparameters=hp, resume=True, snapshot_every=10**9)
    manifest = train(cfg2, show_progress=False)
    cks = manifest["runs"][algo]["checkpoints"]
    assert len(cks) == 2 and cks[1]["timesteps"] >= 2 * steps and cks[0] == first
    algo_cls = PPO if algo == "ppo" else SAC
    model = algo_cls.load(out / cks[1]["zip"], device="cpu")
    assert model.num_timesteps == cks[1]["timesteps"]
    # the export equals SB3's deterministic actions
    loaded = load_controller(str(out / cks[1]["dir"]), get_domain())
    obs = np.random.default_rng(1).normal(size=(64, 8)).astype(np.float32)
    np.testing.assert_allclose(loaded.controller.act(obs), model.predict(obs, deterministic=True)[0], atol=1e-5)
    assert loaded.name == cks[1]["name"]
    for rel, digest in cks[1]["sha256"].items():
        assert sha256_file(out / rel) == digest
    # a resume with other settings is refused, nothing overwritten
    with pytest.raises(InvalidInputError, match="expected the same seed"):
        train(TrainConfig(algo=algo, timesteps=2 * steps, checkpoint_every=steps, conditions="paper", seed=4, out=out,
                          n_envs=2, hyperparameters=hp, resume=True), show_progress=False)


def test_train_cli_bad_input(tmp_path):
    cases = [
        (["--algo", "dqn"], "expected one of"),
        (["--algo", "ppo", "--timesteps", "ten"], "expected --timesteps like 10M"),
        (["--algo", "ppo", "--timesteps", "0"], "positive whole number"),
        (["--algo", "ppo", "--timesteps", "1M", "--checkpoint-every", "2M"], "expected a checkpoint interval ≤"),
        (["--algo", "ppo", "--conditions", "moon"], "expected conditions among"),
    ]
    for extra, fragment in cases:
        assert_one_line_error(run_cli("train", "--out", str(tmp_path / "z"), *extra), 2, fragment)
    # an output directory holding a run of this algorithm, without --resume
    zoo = tmp_path / "zoo"
    zoo.mkdir()
    (zoo / "manifest.json").write_text(json.dumps({"format": "clearance-zoo", "version": 1, "controllers": [],
                                                   "runs": {"ppo": {"settings": {}}}}))
    before = (zoo / "manifest.json").read_text()
    assert_one_line_error(run_cli("train", "--algo", "ppo", "--timesteps", "2k", "--checkpoint-every", "1k",
                                  "--out", str(zoo)), 2, "expected --resume to continue the ppo run")
    assert (zoo / "manifest.json").read_text() == before


def test_committed_zoo_manifest_matches_files():
    from clearance.policies.base import sha256_file

    manifest_path = REPO / "models" / "manifest.json"
    if not manifest_path.exists():
        pytest.skip("no zoo committed yet")
    manifest = json.loads(manifest_path.read_text())
    assert manifest["format"] == "clearance-zoo"
    checked = 0
    for run in manifest["runs"].values():
        for ck in run.get("checkpoints", []):
            for rel, digest in ck["sha256"].items():
                assert sha256_file(REPO / "models" / rel) == digest, rel
                checked += 1
            assert re.fullmatch(r"([A-Z][A-Z0-9]*-)*(PPO|SAC)-\d+(\.\d+)?[kM]", ck["name"])
    names = {c["name"] for c in manifest["controllers"]}
    assert names == {ck["name"] for run in manifest["runs"].values() for ck in run.get("checkpoints", [])}


def test_train_json_validates_against_the_output_schema(tmp_path):
    from tests.cli.helpers import assert_matches_output_schema, run_json

    code, out = run_json("train", "--algo", "ppo", "--timesteps", "1k", "--checkpoint-every", "1k", "--out",
                         str(tmp_path / "zoo"), "--n-envs", "2", "--hp", "n_steps=256", timeout=600)
    assert code == 0
    assert out["command"] == "train" and out["schema_version"] == 1
    assert_matches_output_schema(out)


@pytest.mark.slow
def test_train_validates_each_checkpoint_with_the_callback_and_the_verdict_is_the_saved_policys(tmp_path):
    """``clearance train --validate-rollouts`` runs ClearanceCallback inside ``learn``: each
    checkpoint's verdict in the manifest is what ``clearance.validate`` says of the saved
    checkpoint on the same seeds (the callback validates after the update: the saved policy)."""
    import clearance
    from clearance.integrations.sb3 import ClearanceCallback
    from clearance.train.runner import TrainConfig, train

    out = tmp_path / "zoo"
    cfg = TrainConfig(algo="ppo", timesteps=1536, checkpoint_every=1024, conditions="nominal", seed=5, out=out,
                      n_envs=2, hyperparameters={"n_steps": 128}, snapshot_every=10**9)
    validator = ClearanceCallback(every=1024, rollouts=6, conditions="nominal", seed=11, workers=1,
                                  allow_no_approval=True)
    cks = train(cfg, show_progress=False, validator=validator)["runs"]["ppo"]["checkpoints"]
    assert [c["nominal_timesteps"] for c in cks] == [1024, 1536]  # the last, partial checkpoint too
    assert validator.timesteps == [c["timesteps"] for c in cks]
    for ck in cks:
        v = ck["validation"]
        assert (v["rollouts"], v["seed"], v["conditions"], v["trials"]) == (6, 11, "nominal", 6)
        again = clearance.validate(str(out / ck["dir"]), conditions="nominal", seed=11, fixed=True, max_rollouts=6, allow_no_approval=True,
                                   min_rollouts=6, workers=1)
        # The mean reward tells the saved policy from the one that collected the last steps.
        assert (again.decision, again.successes, again.approval_probability, again.to_dict()["mean_reward"]) == (
            v["decision"], v["successes"], v["approval_probability"], v["mean_reward"])


def test_train_cli_refuses_a_negative_validation_size(tmp_path):
    assert_one_line_error(run_cli("train", "--algo", "ppo", "--timesteps", "2k", "--checkpoint-every", "1k",
                                  "--out", str(tmp_path / "z"), "--validate-rollouts", "-1"), 2,
                          "expected --validate-rollouts ≥ 0")
    assert not (tmp_path / "z").exists()
