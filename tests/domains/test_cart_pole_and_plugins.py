import numpy as np
import pytest

from clearance.domains import Domain, get_domain, list_domains, load_conditions
from clearance.rollout import RolloutTask, run_inline
from tests.cli.helpers import assert_decided, assert_one_line_error, run_cli, run_json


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
                         "--max-rollouts", "40", "--allow-no-approval", "--min-rollouts", "10", "--quiet")
    assert out["domain"] == "pendulum" and out["trials"] == 40 and out["successes"] >= 35
    assert out["end_reasons"] == {"timeout": 40}
    code, out = run_json("domains", "--domain", "examples.pendulum_domain:make_domain")
    (row,) = out["domains"]
    assert row["name"] == "examples.pendulum_domain:make_domain"
    # Its end reasons, declared in the plug-in and read through the probed snapshot, with the protocol's error.
    assert row["end_reasons"]["timeout"] == {"meaning": "the 200-step episode ran to its end", "truncated": True}
    assert sorted(row["end_reasons"]) == ["error", "timeout"]


def test_user_domain_report_and_replay(tmp_path):
    ledger = tmp_path / "l.sqlite"
    run_json("validate", "--domain", "examples.pendulum_domain:make_domain", "--controller", "energy-pd",
             "--conditions", "windy", "--max-rollouts", "30", "--allow-no-approval", "--min-rollouts", "30", "--ledger", str(ledger), "--quiet")
    assert run_cli("report", str(ledger), "--out", str(tmp_path / "r.html")).returncode == 0
    # The ledger names a module: replay imports it only when the user names it too.
    assert_one_line_error(run_cli("replay", str(ledger), "--index", "2"), 2,
                          "--domain examples.pendulum_domain:make_domain on the command line")
    code, rep = run_json("replay", str(ledger), "--index", "2", "--domain", "examples.pendulum_domain:make_domain")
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
                                  "zero", "--max-rollouts", "5", "--allow-no-approval", "--min-rollouts", "5", "--quiet"), 2,
                          "expected outcome records holding 'x'")


# -- domains from other packages, and check_domain -------------------------------------

import os as _os  # noqa: E402
from pathlib import Path as _Path  # noqa: E402

import pytest as _pytest  # noqa: E402

from clearance.domains import check_domain as _check_domain  # noqa: E402
from clearance.domains.check import DomainCheckError as _DomainCheckError  # noqa: E402
from tests.cli.helpers import run_cli as _run_cli  # noqa: E402

_REPO = _Path(__file__).resolve().parents[2]


def _plugin_path(tmp_path) -> dict:
    """An installed distribution declaring a domain entry point, as pip would leave it."""
    info = tmp_path / "pendulum_plugin-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: pendulum-plugin\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[clearance.domains]\npendulum = examples.pendulum_domain:make_domain\n")
    return {"PYTHONPATH": f"{tmp_path}{_os.pathsep}{_REPO}"}


def test_an_entry_point_domain_is_listed_checked_and_validated(tmp_path):
    env = _plugin_path(tmp_path)
    listed = _run_cli("domains", "--check", "--json", env=env)
    assert listed.returncode == 0, listed.stderr
    rows = {d["name"]: d for d in __import__("json").loads(listed.stdout)["domains"]}
    assert rows["pendulum"]["source"] == "entry point examples.pendulum_domain:make_domain"
    assert rows["pendulum"]["checked"] and rows["lunar-lander"]["checked"]
    run = _run_cli("validate", "--domain", "pendulum", "--controller", "energy-pd", "--max-rollouts", "40", "--allow-no-approval",
                   "--json", env=env)
    assert_decided(run)
    assert __import__("json").loads(run.stdout)["domain"] == "pendulum"


def test_check_domain_accepts_the_built_ins_and_the_example():
    from examples.pendulum_domain import make_domain

    for d in (get_domain("lunar-lander"), get_domain("cart-pole"), make_domain()):
        _check_domain(d)


def test_check_domain_names_what_a_broken_plugin_gets_wrong():
    from examples.pendulum_domain import make_domain

    class WrongShape:
        def __init__(self):
            self.inner = make_domain()

        def __getattr__(self, name):
            return getattr(self.inner, name)

        name, observation_dim = "wrong", 5
        action_dim, outcome_quantities = 1, make_domain().outcome_quantities

        def presets(self): return self.inner.presets()
        def parameter_ranges(self): return self.inner.parameter_ranges()
        def resolve_conditions(self, d): return self.inner.resolve_conditions(d)
        def default_spec(self): return self.inner.default_spec()
        def make_simulator(self, render_mode=None): return self.inner.make_simulator(render_mode)
        def builtin_controllers(self): return self.inner.builtin_controllers()

    with _pytest.raises(_DomainCheckError, match=r"observations of shape \(5,\)"):
        _check_domain(WrongShape())

    class NotADomain:
        name = "x"

    with _pytest.raises(_DomainCheckError, match="without"):
        _check_domain(NotADomain())
