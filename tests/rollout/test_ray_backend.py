import pytest

from clearance.domains import get_domain, load_conditions
from clearance.evidence import Ledger
from clearance.policies import load_controller
from clearance.stats import BayesianRule
from clearance.validate import CampaignSettings, run_campaign
from tests.cli.helpers import assert_one_line_error, run_cli

ray = pytest.importorskip("ray")


@pytest.fixture(scope="module")
def local_ray():
    from clearance.rollout.ray_backend import RayBackend

    ray.init(num_cpus=2, include_dashboard=False, logging_level="ERROR", log_to_driver=False)
    yield RayBackend(chunk_size=4)
    ray.shutdown()


def rows(path):
    with Ledger(path, create=False, readonly=True) as led:
        return [(r.index, r.seed, r.safe, r.reward, r.length, r.end_reason, r.conditions, r.record, r.flags)
                for r in led.rollouts(led.campaign().id)]


def settings(tmp_path, name, **kw):
    d = get_domain()
    return CampaignSettings(domain=d, controller=load_controller("tuned-heuristic", d),
                            conditions=load_conditions(d, "paper"), spec=d.default_spec(),
                            rule=BayesianRule(min_rollouts=10, max_rollouts=24), master_seed=3,
                            ledger=tmp_path / name, **kw)


@pytest.mark.slow
def test_ray_and_local_ledgers_agree_row_by_row(tmp_path, local_ray):
    a = run_campaign(settings(tmp_path, "local.sqlite", fixed=True, workers=2)).payload
    b = run_campaign(settings(tmp_path, "ray.sqlite", fixed=True, backend=local_ray)).payload
    assert rows(tmp_path / "local.sqlite") == rows(tmp_path / "ray.sqlite")
    assert a["decision"] == b["decision"] and a["successes"] == b["successes"]


@pytest.mark.slow
def test_ray_sequential_stops_and_decides_like_local(tmp_path, local_ray):
    a = run_campaign(settings(tmp_path, "l.sqlite", workers=2)).payload
    b = run_campaign(settings(tmp_path, "r.sqlite", backend=local_ray)).payload
    assert (a["decision"], a["stopping_time"], a["successes"]) == (b["decision"], b["stopping_time"], b["successes"])


def test_unreachable_address_is_one_line(tmp_path):
    proc = run_cli("validate", "--controller", "tuned-heuristic", "--backend", "ray", "--address", "127.0.0.1:1",
                   "--max-rollouts", "5", "--min-rollouts", "5", "--quiet", timeout=180,
                   env={"RAY_gcs_rpc_server_connect_timeout_s": "3"})
    assert_one_line_error(proc, 2, "expected a reachable Ray cluster at 127.0.0.1:1")


def test_address_without_ray_backend():
    assert_one_line_error(run_cli("validate", "--controller", "tuned-heuristic", "--address", "auto"), 2,
                          "expected --address only with --backend ray")


@pytest.mark.slow
def test_a_lost_ray_worker_is_rerun(tmp_path, local_ray):
    import os

    from clearance.policies.base import LoadedController
    from tests.hardening.crashing_controllers import DiesOnceInRayWorker

    flag = tmp_path / "die-once"
    flag.write_text("1")
    d = get_domain()
    dying = LoadedController(DiesOnceInRayWorker(str(flag), os.getpid()), "tuned-heuristic", "1" * 64, "x", "builtin")
    calm = LoadedController(DiesOnceInRayWorker("", os.getpid()), "tuned-heuristic", "1" * 64, "x", "builtin")
    base = dict(domain=d, conditions=load_conditions(d, "paper"), spec=d.default_spec(),
                rule=BayesianRule(min_rollouts=10, max_rollouts=24), master_seed=3, fixed=True)
    run_campaign(CampaignSettings(controller=dying, backend=local_ray, ledger=tmp_path / "ray.sqlite", **base))
    assert not flag.exists(), "the fault was never triggered"
    run_campaign(CampaignSettings(controller=calm, workers=1, ledger=tmp_path / "local.sqlite", **base))
    assert rows(tmp_path / "ray.sqlite") == rows(tmp_path / "local.sqlite")
