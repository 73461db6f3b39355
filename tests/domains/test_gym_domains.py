"""``--domain gym:ENV_ID`` (issue 22, part 2): any registered Gymnasium environment with no code —
its own episode under nominal, the quantities a spec may name, conditions on unwrapped
attributes and generic perturbations, restored between rollouts."""

import json
import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from clearance.conditions import ConditionDistribution, Fixed, Uniform
from clearance.domains.gym_env import GymDomain
from clearance.errors import ConfigError
from clearance.evidence import Ledger
from clearance.rollout.engine import RolloutTask, run_inline, simulate
from clearance.safety import Constraint, SafetySpec
from tests.cli.helpers import assert_decided, assert_one_line_error, run_cli
from tests.policies.discrete_controllers import cart_push

POLE = SafetySpec("upright", (Constraint("pole", "obs.2.max_abs", "abs_max", 0.2),))


class _Fn:
    def __init__(self, fn):
        self.fn = fn

    def act(self, observations, generators=None):
        return np.asarray(self.fn(observations), dtype=np.float64).reshape(len(observations), -1)


def test_nominal_is_gymnasiums_own_episode_row_for_row(tmp_path):
    spec = tmp_path / "pole.toml"
    spec.write_text('[[constraint]]\nname = "pole"\nquantity = "obs.2.max_abs"\nabs_max = 0.2\n')
    ledger = tmp_path / "l.sqlite"
    proc = run_cli("validate", "--domain", "gym:CartPole-v1", "--controller", "tests.policies.discrete_controllers:cart_push",
                   "--spec", str(spec), "--fixed", "--max-rollouts", "8", "--allow-no-approval", "--ledger", str(ledger), "--json", "--quiet",
                   timeout=180)
    assert_decided(proc)
    assert json.loads(proc.stdout)["domain"] == "gym:CartPole-v1"
    with Ledger(ledger, create=False, readonly=True) as led:
        rows = list(led.rollouts(led.campaign().id))
    for row in rows:  # a plain Gymnasium loop, the recorded seed, the same policy
        env = gym.make("CartPole-v1")
        obs, _ = env.reset(seed=row.seed)
        total, steps, done = 0.0, 0, False
        while not done:
            obs, r, term, trunc, _ = env.step(int(cart_push(obs[None, :].astype(np.float32))[0]))
            total, steps, done = total + float(r), steps + 1, term or trunc
        assert (row.reward, row.length) == (total, steps)
        assert row.record["return"] == total and row.record["terminated"] + row.record["truncated"] == 1.0


def test_without_a_spec_it_refuses_with_an_example():
    proc = run_cli("validate", "--domain", "gym:CartPole-v1", "--controller", "random", "--max-rollouts", "5", "--allow-no-approval",
                   timeout=120)
    assert_one_line_error(proc, 2, "--spec FILE for gym:CartPole-v1", "obs.2.max_abs", "clearance domains")


def test_attributes_change_the_outcome_and_are_restored_between_rollouts():
    d = GymDomain("CartPole-v1")
    controller = _Fn(cart_push)
    nominal = d.resolve_conditions(d.presets()["nominal"])
    heavy = d.resolve_conditions(ConditionDistribution("heavy", {"attr.length": Fixed(1.8), "attr.masspole": Fixed(0.9)}))
    sim = d.make_simulator()
    base = run_inline(RolloutTask(d, controller, nominal, POLE, master_seed=2, batch_size=1), range(3))
    changed = list(simulate(RolloutTask(d, controller, heavy, POLE, master_seed=2, batch_size=1), range(3),
                            simulators=[sim]))
    again = list(simulate(RolloutTask(d, controller, nominal, POLE, master_seed=2, batch_size=1), range(3),
                          simulators=[sim]))
    assert [r.record for r in changed] != [r.record for r in base]
    assert [(r.reward, r.record) for r in again] == [(r.reward, r.record) for r in base]  # the reused slot forgot


def test_generic_perturbations_and_a_continuous_env():
    from tests.policies.discrete_controllers import pendulum_pd

    d = GymDomain("Pendulum-v1")
    assert d.action_space.kind == "box" and d.observation_dim == 3
    spec = SafetySpec("still", (Constraint("still", "obs.2.final", "abs_max", 1.0),))
    rows = {}
    for name, extra in (("nominal", {}), ("shaken", {"obs_noise": Fixed(0.2), "action_gain": Uniform(0.5, 0.9),
                                                     "action_delay": Fixed(2.0)})):
        g = d.resolve_conditions(ConditionDistribution(name, extra))
        rows[name] = run_inline(RolloutTask(d, _Fn(pendulum_pd), g, spec, master_seed=4, batch_size=2), range(2))
    assert [r.reward for r in rows["nominal"]] != [r.reward for r in rows["shaken"]]
    assert all(r.length == 200 and r.end_reason == "truncated" for r in rows["nominal"])


def test_conditions_that_do_not_apply_are_refused():
    d = GymDomain("CartPole-v1")
    for marginals, fragment in (({"attr.nonexistent": Fixed(1.0)}, "condition parameters among"),
                                ({"make.render_fps": Uniform(1, 2)}, "as a fixed value"),
                                ({"action_gain": Fixed(2.0)}, r"Discrete\(2\) actions"),
                                ({"make.no_such_kwarg": Fixed(1)}, "gym.make")):
        with pytest.raises(ConfigError, match=fragment):
            d.resolve_conditions(ConditionDistribution("bad", marginals))


class _CostEnv(gym.Env):
    """A registered environment reporting a numeric info['cost'] (Safety-Gymnasium's convention)."""

    observation_space = gym.spaces.Box(-10, 10, (2,), dtype=np.float32)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(2, np.float32), {"cost": 0.0}

    def step(self, action):
        self.t += 1
        return np.full(2, self.t, np.float32), 1.0, self.t >= 5, False, {"cost": float(action)}


def test_info_keys_are_quantities():
    gym.register("ClearanceTest/Cost-v0", entry_point=_CostEnv)
    d = GymDomain("ClearanceTest/Cost-v0")
    assert {"info.cost.sum", "info.cost.max", "info.cost.final"} <= set(d.outcome_quantities)
    spec = SafetySpec("cheap", (Constraint("cost", "info.cost.sum", "max", 2.5),))
    g = d.resolve_conditions(d.presets()["nominal"])
    (row,) = run_inline(RolloutTask(d, _Fn(lambda o: np.ones(len(o))), g, spec, master_seed=0, batch_size=1), [0])
    assert row.record["info.cost.sum"] == 5.0 and not row.safe and row.end_reason == "terminated"


class _Steady:
    """A fixed torque pattern: MuJoCo's physics alone decides the rollout."""

    def act(self, observations, generators=None):
        return np.tile([0.3, -0.2, 0.1], (len(observations), 1))


def test_mujoco_randomization_changes_outcomes_and_is_restored():
    """Scaled masses and gravity change a Hopper rollout; the same slot, reused for nominal
    after the heavy one, reproduces the nominal rollout bitwise (the model was restored)."""
    pytest.importorskip("mujoco")
    d = GymDomain("Hopper-v5")
    assert {"mujoco.body_mass", "mujoco.geom_friction", "mujoco.actuator_gear", "mujoco.dof_damping",
            "mujoco.gravity"} <= set(d.parameter_ranges())
    spec = SafetySpec("never falls", (Constraint("healthy", "terminated", "max", 0.0),))
    nominal = d.resolve_conditions(d.presets()["nominal"])
    heavy = d.resolve_conditions(ConditionDistribution("heavy", {"mujoco.body_mass": Fixed(2.0),
                                                                 "mujoco.gravity": Fixed(1.3)}))
    fresh = run_inline(RolloutTask(d, _Steady(), nominal, spec, master_seed=1, batch_size=1), range(2))
    sim = d.make_simulator()
    changed = list(simulate(RolloutTask(d, _Steady(), heavy, spec, master_seed=1, batch_size=1), range(2),
                            simulators=[sim]))
    reused = list(simulate(RolloutTask(d, _Steady(), nominal, spec, master_seed=1, batch_size=1), range(2),
                           simulators=[sim]))
    assert [r.reward for r in changed] != [r.reward for r in fresh]
    assert [(r.reward, r.length, r.record) for r in reused] == [(r.reward, r.length, r.record) for r in fresh]


def test_highway_config_and_vehicle_behaviour_change_outcomes_and_are_restored():
    """highway-env's settings (``config.*``, read at reset) and the other vehicles' behaviour
    (``vehicles.*``, set on each after the reset that creates them) change a rollout; the same
    slot reused for nominal reproduces the nominal rollouts exactly (the config was restored)."""
    pytest.importorskip("highway_env")
    d = GymDomain("highway_env:highway-fast-v0")
    assert {"config.vehicles_density", "vehicles.TIME_WANTED", "vehicles.POLITENESS"} <= set(d.parameter_ranges())
    assert "info.crashed.sum" in d.outcome_quantities
    spec = SafetySpec("never crashed", (Constraint("no crash", "info.crashed.sum", "max", 0.0),))
    faster = _Fn(lambda o: np.full(len(o), 3.0))  # highway-env's FASTER: always speeding up
    nominal = d.resolve_conditions(d.presets()["nominal"])
    dense = d.resolve_conditions(ConditionDistribution("dense", {"config.vehicles_density": Fixed(2.5),
                                                                 "vehicles.TIME_WANTED": Fixed(0.2)}))
    task = RolloutTask(d, faster, nominal, spec, master_seed=2, batch_size=1)
    fresh = run_inline(task, range(2))
    sim = d.make_simulator()
    changed = list(simulate(RolloutTask(d, faster, dense, spec, master_seed=2, batch_size=1), range(2),
                            simulators=[sim]))
    assert sim.env.unwrapped.config["vehicles_density"] == 2.5
    assert all(v.TIME_WANTED == 0.2 for v in sim.env.unwrapped.road.vehicles[1:])
    reused = list(simulate(task, range(2), simulators=[sim]))
    assert [(r.reward, r.length) for r in changed] != [(r.reward, r.length) for r in fresh]
    assert [(r.reward, r.length, r.record) for r in reused] == [(r.reward, r.length, r.record) for r in fresh]
    assert sim.env.unwrapped.config["vehicles_density"] == 1


def test_config_and_vehicle_parameters_exist_only_where_the_env_has_them():
    d = GymDomain("CartPole-v1")
    assert not [k for k in d.parameter_ranges() if k.startswith(("config.", "vehicles."))]
    with pytest.raises(ConfigError, match="condition parameters among"):
        d.resolve_conditions(ConditionDistribution("x", {"config.vehicles_density": Fixed(2.0)}))


def test_the_driving_examples_dqn_rows_are_sb3s_own_predict_loop():
    """The committed highway-env agent (SB3 DQN, a 5×5 kinematics observation that MlpPolicy
    flattens), read without unpickling: each nominal row's return and length equal SB3's
    ``predict(deterministic=True)`` loop on the row's recorded env seed."""
    pytest.importorskip("highway_env")
    sb3 = pytest.importorskip("stable_baselines3")
    from clearance.policies.loader import load_controller_here

    zip_path = "examples/highway/dqn-highway-fast.zip"
    d = GymDomain("highway_env:highway-fast-v0")
    spec = SafetySpec("never crashed", (Constraint("no crash", "info.crashed.sum", "max", 0.0),))
    controller = load_controller_here(zip_path, d).controller
    rows = run_inline(RolloutTask(d, controller, d.resolve_conditions(d.presets()["nominal"]), spec,
                                  master_seed=5, batch_size=2), range(3))
    model = sb3.DQN.load(zip_path, device="cpu")
    env = gym.make("highway_env:highway-fast-v0")
    for row in rows:
        obs, _ = env.reset(seed=row.seed)
        total, steps, done, crashed = 0.0, 0, False, False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, r, term, trunc, info = env.step(int(action))
            total, steps, done, crashed = total + float(r), steps + 1, term or trunc, crashed or info["crashed"]
        assert (row.reward, row.length) == (total, steps)
        assert row.safe is not crashed


def test_clearance_domains_name_describes_one_domain():
    proc = run_cli("domains", "gym:CartPole-v1", timeout=120)
    assert proc.returncode == 0, proc.stderr
    for fragment in ("gym:CartPole-v1", "Discrete(2)", "attr.length", "obs_noise", "obs.2.max_abs"):
        assert fragment in proc.stdout, fragment
    assert "lunar-lander" not in proc.stdout  # only the one named
    code, out = run_json_domains("gym:CartPole-v1")
    assert code == 0 and [d["name"] for d in out["domains"]] == ["gym:CartPole-v1"]
    assert "attr.length" in out["domains"][0]["parameters"]
    assert_one_line_error(run_cli("domains", "cart-pole", "--domain", "lunar-lander", timeout=60), 2,
                          "one domain to describe")


def run_json_domains(name):
    proc = run_cli("domains", name, "--json", timeout=120)
    return proc.returncode, json.loads(proc.stdout)


def _reference_info_statistics(infos, key):
    """The running sum, max and final value, one step at a time (what each step once did)."""
    total, peak, final = 0.0, -math.inf, None
    for info in infos:
        v = info.get(key) if isinstance(info, dict) else None
        if isinstance(v, (bool, int, float, np.number)):
            total += float(v)
            peak = max(peak, float(v))
            final = float(v)
    return total, (peak if final is not None else None), final


_INFO_VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, -0.0, 1e308, -1e-320, math.nan]),
    st.integers(-2**60, 2**60), st.booleans(), st.none(), st.just("text"),
    st.floats(width=32).map(np.float32), st.integers(-100, 100).map(np.int64))


@settings(max_examples=300, deadline=None)
@given(st.one_of(
    st.lists(st.one_of(st.dictionaries(st.sampled_from(["cost", "other"]), _INFO_VALUES, max_size=2), st.just(None)),
             max_size=40),
    st.lists(st.builds(lambda v: {"cost": v}, st.one_of(  # every step a number: the numpy path
        st.floats(allow_nan=True), st.sampled_from([0.0, -0.0, -1e-320]), st.booleans(), st.integers(-2**53, 2**53))),
        max_size=40)))
def test_info_statistics_are_the_running_ones_bit_for_bit(infos):
    """The end-of-episode statistics (numpy for an all-number column) equal a step-by-step
    running sum, max and final value: the same bits, −0.0 and NaN included."""
    from clearance.domains.gym_env import info_statistics as _info_statistics

    got, want = _info_statistics(infos, "cost"), _reference_info_statistics(infos, "cost")
    assert [repr(v) for v in got] == [repr(v) for v in want]


@pytest.mark.parametrize("env_id,algo", [("Hopper-v5", "PPO"), ("Pendulum-v1", "SAC")])
def test_continuous_rows_are_sb3s_own_predict_loop(tmp_path, env_id, algo):
    """A MuJoCo env and a squashed-Gaussian SAC: with SB3's own loader (``--trust-model-code``,
    which calls it one row at a time in any batch) each nominal row is SB3's ``predict(deterministic=True)`` loop on the row's
    seed, bit for bit (the same physics binary, the same actions); read without unpickling (the numpy forward,
    float64 instead of torch's float32) the same episodes to within float32's accuracy."""
    if env_id.startswith("Hopper"):
        pytest.importorskip("mujoco")
    sb3 = pytest.importorskip("stable_baselines3")
    from clearance.policies.loader import load_controller_here

    model = getattr(sb3, algo)("MlpPolicy", gym.make(env_id), seed=1, device="cpu")
    model.save(tmp_path / "m.zip")
    d = GymDomain(env_id)
    spec = SafetySpec("any", (Constraint("len", "length", "min", 0.0),))
    nominal = d.resolve_conditions(d.presets()["nominal"])
    source = f"sb3:{tmp_path / 'm.zip'}"
    trusted, numpy_rows = (run_inline(RolloutTask(d, load_controller_here(source, d, trust_model_code=trust).controller,
                                                  nominal, spec, master_seed=4, batch_size=2), range(2))
                           for trust in (True, False))
    env = gym.make(env_id)
    for t_row, n_row in zip(trusted, numpy_rows):
        obs, _ = env.reset(seed=t_row.seed)
        total, steps, done = 0.0, 0, False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, r, term, trunc, _ = env.step(action)
            total, steps, done = total + float(r), steps + 1, term or trunc
        assert (t_row.reward, t_row.length) == (total, steps)
        assert n_row.seed == t_row.seed and n_row.length == steps
        assert n_row.reward == pytest.approx(total, rel=1e-4, abs=1e-4)


@pytest.mark.parametrize(("env_id", "fragment"), [("LyingTerminated-v0", "terminated as a bool"),
                                                   ("LyingObservation-v0", "a numeric observation"),
                                                   ("LyingReward-v0", "a number as the reward")])
def test_an_env_that_breaks_the_step_protocol_is_the_domains_error(env_id, fragment, tmp_path, capsys):
    # They were the controller's unsafe rollouts (REJECT), and a reward of '1.0' was coerced and approved.
    from clearance.cli import main

    spec = tmp_path / "spec.toml"
    spec.write_text('[[constraint]]\nname = "long"\nquantity = "length"\nmin = 1\n')
    argv = ["validate", "--domain", f"gym:tests.domains.lying_envs:{env_id}", "--controller", "random", "--spec",
            str(spec), "--workers", "1", "--quiet"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and fragment in err and env_id in err, err
    honest = [a.replace(env_id, "LyingNone-v0") for a in argv]
    assert main(honest) == 0  # the same env without the lie: 58 safe rollouts approve


def test_a_slot_alternating_make_values_restores_each_env_to_its_own_model(monkeypatch):
    """A slot keeps one env per make.* value; switching back to one scaled its MuJoCo model from
    the defaults of the env built last (issue 32). Each env now keeps its own build, for every
    kind of condition set on the environment."""
    import clearance.domains.gym_env.episode as episode
    from clearance.domains.gym_env.appliers import APPLIERS

    domain = GymDomain("CartPole-v1")
    built, restored = {}, []
    monkeypatch.setattr(episode, "make_env", lambda env_id, render_mode=None, **kw: built.setdefault(
        tuple(sorted(kw.items())), gym.make(env_id)))
    for applier in APPLIERS:
        monkeypatch.setattr(applier, "built", lambda env: {"built_for": id(env)})
        monkeypatch.setattr(applier, "before_reset", lambda env, as_built, values: restored.append((id(env), as_built)))
    sim = episode.GymSimulator(domain)
    for value in (1, 2, 1):
        sim.start({"make.variant": value}, 0, np.random.default_rng(0))
    assert len(built) == 2 and len(restored) == 3 * len(APPLIERS)
    assert all(as_built == {"built_for": env} for env, as_built in restored)


def test_a_reused_slot_restores_cart_pole_attributes_before_each_rollout():
    """attr.* is set from the build each time: a rollout without it runs on the env's defaults."""
    sim = GymDomain("CartPole-v1").make_simulator()
    sim.start({"attr.length": 2.0}, 0, np.random.default_rng(0))
    assert sim.env.unwrapped.length == 2.0
    sim.start({}, 0, np.random.default_rng(0))
    assert sim.env.unwrapped.length == 0.5


def test_info_statistics_that_overflow_are_inf_without_a_numpy_warning():
    """A cost summing past the largest double is inf, as the step-by-step sum gives it, and says nothing on stderr
    (numpy's 'overflow encountered in accumulate' reached the suite's output from a generated case)."""
    import warnings

    from clearance.domains.gym_env import info_statistics as _info_statistics

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        total, peak, final = _info_statistics([{"cost": 1.7e308}, {"cost": 1.7e308}], "cost")
    assert (total, peak, final) == (float("inf"), 1.7e308, 1.7e308)
