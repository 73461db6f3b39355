"""The callback's scalars where people look: a TensorBoard event file SB3 wrote, read back."""

import pytest

from tests.requires import requires

pytestmark = requires("stable_baselines3", "tensorboard")


def _scalars(folder):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    (events,) = [p for p in folder.rglob("events.out.tfevents.*")]
    acc = EventAccumulator(str(events.parent))
    acc.Reload()
    return {tag: [(e.step, e.value) for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}


def test_a_training_run_shows_the_clearance_scalars_in_tensorboard(tmp_path):
    import stable_baselines3 as sb3

    from clearance.integrations.sb3 import ClearanceCallback, scalars_of

    model = sb3.PPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=32, seed=0, device="cpu",
                    tensorboard_log=str(tmp_path))
    cb = ClearanceCallback(every=64, rollouts=5, seed=1, workers=1, allow_no_approval=True)
    model.learn(128, callback=cb)
    logged = _scalars(tmp_path)
    assert len(cb.history) >= 2
    for verdict, step in zip(cb.history, cb.timesteps):
        for name, value in scalars_of(verdict).items():
            assert (step, pytest.approx(value, abs=1e-6)) in logged[name], (name, logged.get(name))
    # Each constraint of the spec has its pass rate, q and 1 − q are there, and the decision as a number.
    pass_rates = [t for t in logged if t.startswith("clearance/pass_rate/")]
    assert pass_rates and set(pass_rates) == {f"clearance/pass_rate/{c}" for c in cb.history[0].constraint_pass_rates}
    assert {"clearance/approval_probability", "clearance/false_approval_risk", "clearance/decision"} <= set(logged)


def test_mlflow_is_refused_before_training_when_it_is_not_installed():
    import importlib.util

    from clearance.errors import InvalidInputError
    from clearance.integrations.sb3 import ClearanceCallback

    if importlib.util.find_spec("mlflow") is not None:
        pytest.skip("mlflow is installed here")
    with pytest.raises(InvalidInputError, match="mlflow installed"):
        ClearanceCallback(every=10, rollouts=5, allow_no_approval=True, mlflow=True)


def test_mlflow_gets_the_same_scalars_at_the_same_steps(tmp_path, monkeypatch):
    """MLflow's API as the callback calls it (a stand-in module: mlflow is not installed here)."""
    import sys
    import types

    import stable_baselines3 as sb3
    from stable_baselines3.common.logger import configure

    from clearance.integrations.sb3 import ClearanceCallback, scalars_of

    calls = []
    fake = types.ModuleType("mlflow")
    fake.log_metrics = lambda metrics, step=None: calls.append((dict(metrics), step))
    monkeypatch.setitem(sys.modules, "mlflow", fake)
    model = sb3.PPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=32, seed=0, device="cpu")
    model.set_logger(configure(str(tmp_path), ["csv"]))
    cb = ClearanceCallback(every=64, rollouts=5, seed=1, workers=1, allow_no_approval=True, mlflow=True)
    model.learn(128, callback=cb)
    assert calls == [(scalars_of(v), step) for v, step in zip(cb.history, cb.timesteps)]
