import numpy as np
import pytest

from clearance.domains import Domain, get_domain, list_domains, load_conditions
from clearance.rollout import RolloutTask, run_inline
from tests.cli.helpers import assert_one_line_error, run_cli, run_json


def test_registry():
    assert {"lunar-lander", "cart-pole"} <= set(list_domains())
    assert isinstance(get_domain("cart-pole"), Domain)


def test_cart_pole_nominal_always_safe_random_never():
    d = get_domain("cart-pole")
    spec = d.default_spec()
    ok = run_inline(RolloutTask(d, d.builtin_controllers()["pd"](), load_conditions(d, "nominal"), spec, 0), range(20))
    assert all(r.safe and r.end_reason == "timeout" and r.length == 500 for r in ok)
    bad = run_inline(RolloutTask(d, d.builtin_controllers()["random"](), load_conditions(d, "nominal"), spec, 0),
                     range(20))
    assert not any(r.safe for r in bad)
    assert all(r.record["survival"] < 1 for r in bad)


def test_cart_pole_masses_are_applied():
    from clearance.domains.cart_pole import CartPoleSimulator

    sim = CartPoleSimulator()
    sim.start({"length": 1.0, "masspole": 0.3, "masscart": 2.0, "force_mag": 7.0, "gravity": 9.0, "gust": 0.0,
               "sensor_noise": 0.0, "initial_spread": 0.0}, 1, np.random.default_rng(0))
    assert sim.env.total_mass == pytest.approx(2.3) and sim.env.polemass_length == pytest.approx(0.3)
    assert np.all(sim.env.state == 0)


def test_cart_pole_validation_makes_a_nontrivial_decision():
    code, out = run_json("validate", "--domain", "cart-pole", "--controller", "pd", "--fixed", "--max-rollouts", "200",
                         "--quiet")
    assert out["conditions"] == "randomized"
    assert 0.85 < out["empirical_success_rate"] < 1.0  # passes sometimes, fails sometimes
    assert set(out["constraint_pass_rates"]) == {"survives", "pole_upright", "stays_centred"}


def test_user_domain_example_runs_unchanged():
    # The README's example: a domain module of the user's, no change to clearance.
    code, out = run_json("validate", "--domain", "examples.pendulum_domain:make_domain", "--controller",
                         "examples.pendulum_domain:EnergyPD", "--conditions", "nominal", "--fixed",
                         "--max-rollouts", "40", "--min-rollouts", "10", "--quiet")
    assert out["domain"] == "pendulum" and out["trials"] == 40 and out["successes"] >= 35
    code, out = run_json("domains", "--domain", "examples.pendulum_domain:make_domain")
    assert "pendulum" in [d["name"] for d in out["domains"]] or any(
        d["name"] == "examples.pendulum_domain:make_domain" for d in out["domains"])


def test_user_domain_report_and_replay(tmp_path):
    ledger = tmp_path / "l.sqlite"
    run_json("validate", "--domain", "examples.pendulum_domain:make_domain", "--controller", "energy-pd",
             "--conditions", "windy", "--max-rollouts", "30", "--min-rollouts", "30", "--ledger", str(ledger), "--quiet")
    assert run_cli("report", str(ledger), "--out", str(tmp_path / "r.html")).returncode == 0
    code, rep = run_json("replay", str(ledger), "--index", "2")
    assert code == 0 and rep["matches"]


def test_bad_domains(tmp_path):
    assert_one_line_error(run_cli("validate", "--domain", "mars", "--controller", "pd"), 2, "expected a domain among")
    assert_one_line_error(run_cli("validate", "--domain", "no_such_pkg_q:make", "--controller", "pd"), 2,
                          "expected an importable domain module")
    assert_one_line_error(run_cli("validate", "--domain", "examples.pendulum_domain:nothing", "--controller", "pd"), 2,
                          "expected a callable 'nothing'")
    assert_one_line_error(run_cli("validate", "--domain", "tests.domains.bad_domains:not_a_domain", "--controller",
                                  "pd"), 2, "expected a factory returning the Domain protocol")
    spec = tmp_path / "s.toml"
    spec.write_text("[[constraint]]\nquantity = 'x'\nabs_max = 0.2\n")
    assert_one_line_error(run_cli("validate", "--domain", "cart-pole", "--controller", "pd", "--spec", str(spec)), 2,
                          "expected spec quantities among", "'x'")
    assert_one_line_error(run_cli("validate", "--domain", "tests.domains.bad_domains:forgetful", "--controller",
                                  "zero", "--max-rollouts", "5", "--min-rollouts", "5", "--quiet"), 2,
                          "expected outcome records holding 'x'")
