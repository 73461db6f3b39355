"""Discrete actions end to end (issue 22, part 1): SB3's discrete policies read without
unpickling and checked against SB3's own predict, the lander's discrete engines under the same
ζ, cart-pole's Gymnasium semantics, and an action outside the space as the controller's error."""

import json
from pathlib import Path

import numpy as np
import pytest

from clearance.domains import get_domain
from clearance.errors import ControllerLoadError
from clearance.evidence import Ledger
from clearance.policies.loader import load_controller
from tests.cli.helpers import assert_decided, run_cli

FIX = Path(__file__).resolve().parents[1] / "fixtures" / "checkpoints"
DISCRETE = ["ppo-discrete-tanh", "a2c-discrete-relu", "dqn-relu", "dqn-tanh", "qrdqn-relu", "ars-linear-discrete",
            "ars-mlp-discrete", "ars-linear-1.6-discrete"]


@pytest.mark.parametrize("family", DISCRETE)
def test_a_discrete_sb3_policy_is_sb3s_predict(family):
    expected = np.load(FIX / f"{family}.expected.npz")
    loaded = load_controller(f"sb3:{FIX / family}.zip", get_domain("lunar-lander-discrete"))
    got = loaded.controller.act(expected["observations"])
    assert got.shape == (1000, 1)
    # The argmax of float64 logits vs torch's of float32 ones: equal but on near-ties.
    assert np.mean(got[:, 0] == expected["actions"]) >= 0.998
    assert loaded.options["forward"] == "portable-1"


def test_without_domain_a_discrete_controller_validates_on_the_discrete_lander():
    proc = run_cli("validate", "--controller", f"sb3:{FIX / 'dqn-relu.zip'}", "--max-rollouts", "8", "--allow-no-approval",
                   "--min-rollouts", "8", "--workers", "1", "--json")
    assert_decided(proc)
    assert json.loads(proc.stdout)["domain"] == "lunar-lander-discrete"
    assert "validating on lunar-lander-discrete" in proc.stderr


def test_a_discrete_controller_on_the_continuous_lander_is_refused():
    with pytest.raises(ControllerLoadError, match=r"Box\(2\) actions"):
        load_controller(f"sb3:{FIX / 'dqn-relu.zip'}", get_domain("lunar-lander"))


def test_the_engine_gains_scale_the_discrete_engines():
    """Same seeds, same controller: only the main engine's gain differs, and so does the rollout."""
    from clearance.conditions import ConditionDistribution, Fixed
    from clearance.rollout.engine import RolloutTask, run_inline

    d = get_domain("lunar-lander-discrete")
    controller = d.builtin_controllers()["expert-heuristic-2"]()
    rows = []
    for gain in (0.85, 1.15):
        g = d.resolve_conditions(ConditionDistribution("g", {"main_engine_gain": Fixed(gain)}, base="paper"))
        rows.append(run_inline(RolloutTask(d, controller, g, d.default_spec(), master_seed=5, batch_size=4), range(4)))
    low, high = rows
    assert all(a.seed == b.seed for a, b in zip(low, high))
    assert [a.record for a in low] != [b.record for b in high]
    assert [a.reward for a in low] != [b.reward for b in high]


def test_an_action_outside_the_space_is_the_controllers_error(tmp_path):
    ledger = tmp_path / "l.sqlite"
    proc = run_cli("validate", "--domain", "lunar-lander-discrete", "--controller",
                   "tests.policies.discrete_controllers:OutOfSpace", "--max-rollouts", "6", "--allow-no-approval", "--min-rollouts", "6",
                   "--fixed", "--workers", "1", "--quiet", "--ledger", str(ledger))
    assert proc.returncode == 1, proc.stderr  # errored rollouts are unsafe: reject
    with Ledger(ledger, create=False, readonly=True) as led:
        rows = list(led.rollouts(led.campaign().id))
    assert rows and all(r.end_reason == "error" and "action 5.0 outside Discrete(4)" in r.error for r in rows)


def test_integer_actions_from_a_plain_function():
    proc = run_cli("validate", "--domain", "lunar-lander-discrete", "--controller",
                   "tests.policies.discrete_controllers:integer_engines", "--max-rollouts", "4", "--allow-no-approval", "--min-rollouts", "4",
                   "--fixed", "--workers", "1", "--json")
    assert_decided(proc)
    assert json.loads(proc.stdout)["errored_rollouts"] == 0


def test_cart_pole_takes_gymnasiums_discrete_actions():
    d = get_domain("cart-pole")
    sim = d.make_simulator()
    import numpy as np_

    obs = sim.start(d.resolve_conditions(d.presets()["nominal"]).sample(np_.random.default_rng(0)), 3,
                    np_.random.default_rng(1))
    _, done = sim.step(np.array([1.0]))
    pushed_right = sim.env.state[1]
    sim.start(d.resolve_conditions(d.presets()["nominal"]).sample(np_.random.default_rng(0)), 3, np_.random.default_rng(1))
    sim.step(np.array([0.0]))
    assert pushed_right > sim.env.state[1] and obs.shape == (4,) and not done


def _zoo_run(logs, algo, env, n, zip_name):
    """A run folder as rl_zoo3 writes it: <algo>/<env>_<n>/<env>.zip and <env>/{args,config}.yml."""
    import shutil

    import yaml

    run = logs / algo / f"{env}_{n}"
    (run / env).mkdir(parents=True)
    shutil.copy(FIX / zip_name, run / f"{env}.zip")
    (run / env / "args.yml").write_text(yaml.dump({"algo": algo, "env": env, "seed": n}))
    (run / env / "config.yml").write_text(yaml.dump({"policy": "MlpPolicy", "normalize": False}))
    return run


def test_rl_zoos_algo_env_folder_names_the_run_and_its_environment(tmp_path):
    logs = tmp_path / "logs"
    _zoo_run(logs, "dqn", "LunarLander-v2", 1, "ppo-discrete.zip")
    _zoo_run(logs, "dqn", "LunarLander-v2", 2, "dqn-relu.zip")
    proc = run_cli("validate", "--algo", "dqn", "--env", "LunarLander-v2", "-f", str(logs), "--max-rollouts", "6", "--allow-no-approval",
                   "--min-rollouts", "6", "--workers", "1", "--json")
    assert_decided(proc)
    out = json.loads(proc.stdout)
    assert out["domain"] == "lunar-lander-discrete" and out["controller"]["spec"].endswith("LunarLander-v2_2")
    assert "LunarLander-v2 (the run's environment) is validated as LunarLander-v3" in proc.stderr
    first = run_cli("validate", "--algo", "dqn", "--env", "LunarLander-v2", "-f", str(logs), "--exp-id", "1",
                    "--max-rollouts", "6", "--allow-no-approval", "--min-rollouts", "6", "--workers", "1", "--json")
    assert json.loads(first.stdout)["controller"]["spec"].endswith("LunarLander-v2_1"), first.stderr
    missing = run_cli("validate", "--algo", "dqn", "--env", "LunarLander-v2", "-f", str(logs), "--exp-id", "7")
    assert missing.returncode == 2 and "--exp-id among [1, 2]" in missing.stderr
    half = run_cli("validate", "--algo", "dqn", "-f", str(logs))
    assert half.returncode == 2 and "--algo and --env together" in half.stderr


def test_a_run_of_another_environment_validates_on_its_gym_domain(tmp_path):
    """RL Zoo's older id (Pendulum-v0) maps to the newest Gymnasium version with the same spaces,
    said in one line; a run whose spaces no version has is refused with one."""
    pytest.importorskip("stable_baselines3")
    import gymnasium as gym
    from stable_baselines3 import PPO

    PPO("MlpPolicy", gym.make("Pendulum-v1"), seed=0, device="cpu").save(tmp_path / "pendulum.zip")
    logs = tmp_path / "logs"
    _zoo_run(logs, "ppo", "Pendulum-v0", 1, "ppo-tanh.zip")  # a lander policy: no Pendulum fits it
    good = _zoo_run(tmp_path / "logs2", "ppo", "Pendulum-v0", 1, "ppo-tanh.zip")
    import shutil

    shutil.copy(tmp_path / "pendulum.zip", good / "Pendulum-v0.zip")
    spec = Path(__file__).resolve().parents[2] / "src" / "clearance" / "examples" / "specs" / "pendulum.toml"
    proc = run_cli("validate", "--controller", str(good), "--spec", str(spec), "--max-rollouts", "4", "--allow-no-approval", "--min-rollouts",
                   "4", "--workers", "1", "--json", timeout=180)
    assert_decided(proc)
    assert json.loads(proc.stdout)["domain"] == "gym:Pendulum-v1"
    assert "Pendulum-v0 (the run's environment) is validated as Pendulum-v1" in proc.stderr
    bad = run_cli("validate", "--algo", "ppo", "--env", "Pendulum-v0", "-f", str(logs), "--spec", str(spec),
                  "--max-rollouts", "4", "--allow-no-approval", timeout=180)
    assert bad.returncode == 2 and "that builds with the run's spaces" in bad.stderr, bad.stderr
