"""One front door: for the same arguments, ``clearance validate --json`` is ``clearance.validate(...).to_dict()``.

Both faces resolve their inputs through ``clearance.runs.inputs``; these tests hold them to it on
every kind of source a user names (a discrete SB3 zip without ``--domain``, an RL Zoo run folder,
a ``module:callable``, an ONNX file, a ``gym:`` domain, a plug-in domain), and count the probes of
a user-code controller: one per command.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import clearance
from clearance.cli import main

ROOT = Path(__file__).resolve().parents[1]
CHECKPOINTS = ROOT / "tests" / "fixtures" / "checkpoints"
VOLATILE = {"wall_seconds", "rollouts_computed_now", "steps"}
SMALL = {"max_rollouts": 4, "min_rollouts": 4, "fixed": True, "workers": 1, "seed": 5, "allow_no_approval": True}
SMALL_ARGV = ["--max-rollouts", "4", "--allow-no-approval", "--min-rollouts", "4", "--fixed", "--workers", "1", "--seed", "5"]

CASES = {
    "discrete sb3 zip, no --domain": (f"sb3:{CHECKPOINTS / 'dqn-relu.zip'}", {}),
    "rl zoo run folder": (str(CHECKPOINTS / "rl-zoo" / "ppo" / "LunarLanderContinuous-v3_1"), {}),
    "module:callable": ("tests.policies.user_controllers:Hover", {}),
    "onnx file": (f"onnx:{CHECKPOINTS / 'lander.onnx'}", {}),
    "gym domain": ("random", {"domain": "gym:CartPole-v1", "spec": str(ROOT / "src" / "clearance" / "examples" / "specs" / "cartpole.toml")}),
    "plug-in domain": ("examples.pendulum_domain:EnergyPD",
                       {"domain": "examples.pendulum_domain:make_domain", "conditions": "nominal"}),
}


def cli_json(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, dict]:
    capsys.readouterr()
    code = main(["validate", *argv, "--json", "--quiet"])
    out = capsys.readouterr().out
    return code, json.loads(out)


def stable(payload: dict) -> dict:
    return {k: v for k, v in payload.items() if k not in VOLATILE}


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_cli_and_the_api_give_the_same_verdict(case, capsys):
    source, options = CASES[case]
    if "onnx" in case:
        pytest.importorskip("onnxruntime")
    argv = ["--controller", source, *SMALL_ARGV]
    for key, value in options.items():
        argv += [f"--{key}", value]
    code, cli = cli_json(capsys, *argv)
    verdict = clearance.validate(source, **SMALL, **options)
    assert stable(verdict.to_dict()) == stable(cli)
    assert code == {"approve": 0, "reject": 1, "continue": 3}[verdict.decision]


def test_a_discrete_zip_runs_on_the_discrete_twin_through_either_door(capsys):
    source = f"sb3:{CHECKPOINTS / 'dqn-relu.zip'}"
    _, cli = cli_json(capsys, "--controller", source, *SMALL_ARGV)
    assert cli["domain"] == "lunar-lander-discrete"
    assert clearance.validate(source, **SMALL).to_dict()["domain"] == "lunar-lander-discrete"


def test_a_user_code_controller_is_probed_once_per_command(capsys, monkeypatch):
    import clearance.policies.isolation.probe as isolated

    probes: list[str] = []
    real = isolated.run_in_child

    def counting(fn, *args, **kw):
        if fn is isolated._load_for_probe:
            probes.append(str(args[1]))  # (the loading function, the source, …)
        return real(fn, *args, **kw)

    monkeypatch.setattr(isolated, "run_in_child", counting)
    code, out = cli_json(capsys, "--controller", "tests.policies.discrete_controllers:integer_engines",
                         "--domain", "lunar-lander-discrete", *SMALL_ARGV)
    assert out["trials"] == 4 and probes == ["tests.policies.discrete_controllers:integer_engines"]
    probes.clear()
    clearance.validate("tests.policies.user_controllers:Hover", **SMALL)
    assert probes == ["tests.policies.user_controllers:Hover"]


def test_a_bare_zip_that_is_not_the_landers_asks_for_its_domain(tmp_path, capsys):
    from clearance.errors import InvalidInputError

    sb3 = pytest.importorskip("stable_baselines3")
    model = sb3.PPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=32, seed=0)
    model.save(tmp_path / "cartpole.zip")
    source = f"sb3:{tmp_path / 'cartpole.zip'}"
    assert main(["validate", "--controller", source, *SMALL_ARGV]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--domain cart-pole" in err and "gym:ENV_ID" in err, err
    with pytest.raises(InvalidInputError, match="--domain cart-pole"):
        clearance.validate(source, **SMALL)
    code, out = cli_json(capsys, "--controller", source, "--domain", "gym:CartPole-v1", "--spec",
                         str(ROOT / "src" / "clearance" / "examples" / "specs" / "cartpole.toml"), *SMALL_ARGV)
    assert out["domain"] == "gym:CartPole-v1" and out["trials"] == 4


def test_a_gym_builtins_identity_is_the_same_in_every_process():
    # It was the repr of a lambda (a memory address): another identity in every process, so a
    # gym campaign of `random` could not be resumed and the CLI and the API disagreed.
    import subprocess
    import sys

    code = ("from clearance.runs.inputs import resolve_inputs; "
            "print(resolve_inputs('random', domain='gym:CartPole-v1', spec='example:cartpole')"
            ".controller.sha256)")
    digests = {subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip() for _ in range(2)}
    assert len(digests) == 1 and len(digests.pop()) == 64
