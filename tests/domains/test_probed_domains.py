"""A plug-in domain's code never runs in the deciding process (issue 25, item 2): its factory,
``presets()``, ``resolve_conditions`` and entry point are probed in a child, so its exit is
not the gate's; ``domains --check`` runs in a child with a time limit."""

import time

import pytest

from tests.cli.helpers import assert_decided, assert_one_line_error, run_process
from tests.domains.test_cart_pole_and_plugins import _plugin_path

VALIDATE = ["validate", "--controller", "random", "--max-rollouts", "10", "--allow-no-approval", "--min-rollouts", "5", "--quiet"]


@pytest.mark.parametrize("factory", ["exits_in_factory", "exits_in_presets", "exits_in_resolve"])
def test_a_domain_exiting_0_ends_its_child_not_the_gate(factory):
    proc = run_process(*VALIDATE, "--domain", f"tests.domains.bad_domains:{factory}", timeout=120)
    assert_one_line_error(proc, 2, "without an answer")


def test_an_entry_point_factory_exiting_0_is_not_the_gates_exit(tmp_path):
    env = _plugin_path(tmp_path)
    (next(tmp_path.glob("*.dist-info")) / "entry_points.txt").write_text(
        "[clearance.domains]\nexiting = tests.domains.bad_domains:exits_in_factory\n")
    assert_one_line_error(run_process(*VALIDATE, "--domain", "exiting", env=env, timeout=120), 2, "exiting")
    listed = run_process("domains", "--json", env=env, timeout=120)
    assert_one_line_error(listed, 2, "without an answer")


def test_domains_check_has_a_time_limit():
    t0 = time.monotonic()
    proc = run_process("domains", "--domain", "tests.domains.bad_domains:hangs_in_step", "--check", "--timeout", "3",
                   timeout=120)
    assert_one_line_error(proc, 2, "within 3 s")
    assert time.monotonic() - t0 < 30


def test_a_plug_in_domain_still_validates_and_replays(tmp_path):
    ledger = tmp_path / "l.sqlite"
    proc = run_process("validate", "--domain", "examples.pendulum_domain:make_domain", "--controller", "energy-pd",
                   "--max-rollouts", "20", "--allow-no-approval", "--min-rollouts", "5", "--quiet", "--ledger", str(ledger), timeout=120)
    assert_decided(proc)
    replay = run_process("replay", str(ledger), "--index", "1", "--domain", "examples.pendulum_domain:make_domain",
                     "--out", str(tmp_path / "r.gif"), timeout=120)
    assert replay.returncode == 0, replay.stderr
    assert (tmp_path / "r.gif").stat().st_size > 0


def test_a_domain_without_built_in_controllers_is_checked_and_validated():
    from clearance.domains import check_domain
    from tests.domains.bad_domains import no_builtins

    check_domain(no_builtins())
    listed = run_process("domains", "--domain", "tests.domains.bad_domains:no_builtins", "--check", timeout=120)
    assert listed.returncode == 0, listed.stderr
    proc = run_process("validate", "--domain", "tests.domains.bad_domains:no_builtins", "--controller",
                   "tests.fakes:ZeroController", "--max-rollouts", "6", "--allow-no-approval", "--min-rollouts", "6", "--quiet", timeout=120)
    assert_decided(proc)


def test_the_example_pendulum_passes_torques_through_as_gymnasium_does():
    """An agent's torque of 1.0 N·m is 1.0 N·m (the example used to clip to ±1 and multiply by
    the 2 N·m limit: twice an RL Zoo SAC agent's gain); the limit saturates, as Gymnasium's."""
    import gymnasium as gym
    import numpy as np

    from examples.pendulum_domain import make_domain

    d = make_domain()
    conditions = d.resolve_conditions(d.presets()["nominal"]).sample(np.random.default_rng(0))
    for torque in (1.0, -0.5, 3.0):
        sim = d.make_simulator()
        sim.start(conditions, 11, np.random.default_rng(1))
        plain = gym.make("Pendulum-v1").unwrapped
        plain.reset(seed=11)
        for _ in range(5):
            sim.step(np.array([torque]))
            plain.step(np.array([torque], dtype=np.float32))
        assert np.array_equal(sim.env.state, plain.state), torque
