"""The Python API: clearance.validate, Verdict, the SB3 callback, the README script."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import clearance
from clearance.errors import ClearanceError
from tests.cli.helpers import run_cli

ROOT = Path(__file__).resolve().parents[1]
VOLATILE = {"wall_seconds", "rollouts_computed_now", "steps"}


def test_the_readme_script_validates_an_sb3_model_from_memory():
    pytest.importorskip("stable_baselines3")
    text = (ROOT / "README.md").read_text()
    script = re.search(r"<!-- python-api-example[^>]*-->\s*```python\n(.*?)```", text, re.S).group(1)
    assert len(script.strip().splitlines()) <= 10
    proc = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    decision, counts = proc.stdout.split()[:2]
    assert (decision, counts) == ("approve", "58/58")  # the example runs to a decision


def test_to_dict_is_what_the_cli_prints_for_the_same_arguments():
    verdict = clearance.validate("tuned-heuristic", conditions="nominal", max_rollouts=40, allow_no_approval=True, seed=3)
    proc = run_cli("validate", "--controller", "tuned-heuristic", "--conditions", "nominal", "--max-rollouts", "40", "--allow-no-approval",
                   "--seed", "3", "--json")
    cli = json.loads(proc.stdout)
    ours = verdict.to_dict()
    assert {k: v for k, v in ours.items() if k not in VOLATILE} == {k: v for k, v in cli.items() if k not in VOLATILE}
    assert proc.returncode == {"approve": 0, "reject": 1, "continue": 3}[verdict.decision]
    assert verdict.posterior.alpha == cli["posterior_alpha"] and verdict.trials == cli["trials"]
    assert len(verdict.rollouts) == cli["rollouts_computed"]


def test_an_sb3_model_in_memory_gives_the_evidence_of_its_zip():
    sb3 = pytest.importorskip("stable_baselines3")
    zip_path = ROOT / "models" / "bc-lowstd-ppo-500k.zip"
    model = sb3.PPO.load(zip_path, device="cpu")
    from_memory = clearance.validate(model, max_rollouts=20, allow_no_approval=True, min_rollouts=20, fixed=True, seed=9)
    from_zip = clearance.validate(f"sb3:{zip_path}", max_rollouts=20, allow_no_approval=True, min_rollouts=20, fixed=True, seed=9)
    rows = lambda v: [(r.index, r.safe, r.reward, r.length) for r in v.rollouts]  # noqa: E731
    assert rows(from_memory) == rows(from_zip)
    assert from_memory.to_dict()["controller"]["kind"] == "sb3-memory"


def test_functions_and_predict_objects_are_controllers():
    def hover(observations):
        return np.tile([0.0, 0.0], (len(observations), 1))

    class Predictor:
        def predict(self, observation, deterministic=True):
            return np.zeros((len(observation), 2)), None

    for c in (hover, Predictor()):
        v = clearance.validate(c, conditions="nominal", max_rollouts=40, allow_no_approval=True)
        assert v.decision == "reject" and v.to_dict()["errored_rollouts"] == 0


def test_bad_arguments_raise_clearance_errors():
    with pytest.raises(ClearanceError, match="expected"):
        clearance.validate(42)
    with pytest.raises(ClearanceError, match="expected"):
        clearance.validate("tuned-heuristic", conditions="no-such-preset")
    with pytest.raises(ClearanceError, match="expected"):
        clearance.validate("tuned-heuristic", rule="not-a-rule.toml")


def test_the_package_exports_the_stats_entry_points_lazily():
    code = ("import sys, clearance; p = clearance.posterior(98, 100); "
            "print(round(p.approval_probability(0.95), 4), 'gymnasium' in sys.modules, 'torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["0.8858", "False", "False"]
    for name in clearance.__all__:
        assert getattr(clearance, name) is not None


def test_the_callback_fills_its_history_and_sb3s_log_during_a_short_ppo_run(tmp_path):
    sb3 = pytest.importorskip("stable_baselines3")
    import csv

    import gymnasium as gym
    from stable_baselines3.common.logger import configure

    from clearance.integrations.sb3 import ClearanceCallback

    model = sb3.PPO("MlpPolicy", gym.make("LunarLander-v3", continuous=True), n_steps=128, batch_size=64,
                    seed=0, device="cpu")
    model.set_logger(configure(str(tmp_path), ["csv"]))
    cb = ClearanceCallback(every=128, rollouts=10, conditions="nominal", seed=1, workers=1, allow_no_approval=True)
    model.learn(384, callback=cb)
    assert len(cb.history) >= 2 and all(v.trials == 10 for v in cb.history)
    assert cb.timesteps == sorted(cb.timesteps)
    with open(tmp_path / "progress.csv") as fh:
        logged = [row["clearance/approval_probability"] for row in csv.DictReader(fh)]
    assert any(logged), logged


def test_the_callback_validates_on_the_env_it_trains_on(tmp_path):
    # A CartPole PPO with the callback ended in a traceback (matmul … size 4 is different from 8):
    # the callback validated on the lander whatever the model trained on.
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.logger import configure

    from clearance.integrations.sb3 import ClearanceCallback

    model = sb3.PPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=32, seed=0, device="cpu")
    model.set_logger(configure(str(tmp_path), ["csv"]))
    cb = ClearanceCallback(every=64, rollouts=5, seed=1, workers=1, allow_no_approval=True)
    model.learn(128, callback=cb)
    assert cb.history and all(v.to_dict()["domain"] == "cart-pole" and v.trials == 5 for v in cb.history)
    spec = ROOT / "src" / "clearance" / "examples" / "specs" / "cartpole.toml"
    cb = ClearanceCallback(every=64, rollouts=5, seed=1, workers=1, allow_no_approval=True,
                           domain="gym:CartPole-v1", spec=spec)
    model.learn(64, callback=cb)
    assert cb.history[-1].to_dict()["domain"] == "gym:CartPole-v1"
    assert cb.history[-1].to_dict()["spec"] == "upright"  # the name example:cartpole gives it


def test_the_callback_selects_among_checkpoints_with_alpha_spending(tmp_path):
    """select=True: the j-th validation is judged by the optimal table for α/(j(j+1)), so the run's
    shares sum below α; an untrained policy is rejected each time and nothing is selected."""
    sb3 = pytest.importorskip("stable_baselines3")
    import gymnasium as gym

    from clearance.errors import InvalidInputError
    from clearance.integrations.sb3 import ClearanceCallback
    from clearance.stats import false_approval_rate, optimal_test

    model = sb3.PPO("MlpPolicy", gym.make("LunarLander-v3", continuous=True), n_steps=128, batch_size=64,
                    seed=0, device="cpu")
    cb = ClearanceCallback(every=128, rollouts=200, conditions="nominal", seed=1, workers=1, select=True)
    model.learn(384, callback=cb)
    j = len(cb.history)
    assert j >= 2 and cb.alpha_shares == [0.05 / (i * (i + 1)) for i in range(1, j + 1)]
    assert sum(cb.alpha_shares) < 0.05 and cb.selected is None
    assert all(v.decision == "reject" for v in cb.history)
    table = optimal_test(alpha=cb.alpha_shares[1], max_rollouts=200).rule
    assert false_approval_rate(table) <= cb.alpha_shares[1]
    record = cb.checkpoint_verdict()
    assert record["alpha_share"] == cb.alpha_shares[-1] and record["family_wise_alpha"] == 0.05
    with pytest.raises(InvalidInputError, match="no rule with select=True"):
        ClearanceCallback(every=10, select=True, rule="rule.toml")


def test_an_in_memory_model_trained_behind_vecnormalize_is_validated_behind_it(tmp_path):
    """clearance.validate(model) — and so ClearanceCallback — applies the model's VecNormalize
    statistics: the verdict equals its saved RL Zoo folder's, row for row, and differs from raw."""
    sb3 = pytest.importorskip("stable_baselines3")
    import gymnasium as gym
    import yaml
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import clearance

    env = VecNormalize(DummyVecEnv([lambda: gym.make("LunarLander-v3", continuous=True)]))
    model = sb3.PPO("MlpPolicy", env, n_steps=128, batch_size=64, seed=0, device="cpu")
    model.learn(256)
    run = tmp_path / "ppo" / "LunarLanderContinuous-v3_1"
    (run / "LunarLanderContinuous-v3").mkdir(parents=True)
    model.save(run / "LunarLanderContinuous-v3.zip")
    env.save(run / "LunarLanderContinuous-v3" / "vecnormalize.pkl")
    (run / "LunarLanderContinuous-v3" / "config.yml").write_text(yaml.dump({"normalize": True}))
    kw = dict(conditions="nominal", seed=3, fixed=True, max_rollouts=8, allow_no_approval=True, min_rollouts=8, workers=1)
    in_memory, folder = clearance.validate(model, **kw), clearance.validate(str(run), **kw)
    rows = lambda v: [(r.safe, r.reward, r.length) for r in sorted(v.rollouts, key=lambda r: r.index)]  # noqa: E731
    assert rows(in_memory) == rows(folder)
    from clearance.api import controller_from_object
    from clearance.domains import get_domain

    loaded = controller_from_object(model, get_domain())
    assert loaded.options == {"vecnormalize": "in memory"}
    model.set_env(DummyVecEnv([lambda: gym.make("LunarLander-v3", continuous=True)]))  # no statistics now
    raw = clearance.validate(model, **kw)
    assert rows(raw) != rows(folder)
    again = clearance.validate(model, vecnormalize=run / "LunarLanderContinuous-v3" / "vecnormalize.pkl", **kw)
    assert rows(again) == rows(folder)  # the vecnormalize= argument is honoured, not dropped
