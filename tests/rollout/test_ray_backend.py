import pytest

from clearance.campaign import CampaignSettings, run_campaign
from clearance.domains import get_domain, load_conditions
from clearance.evidence import Ledger
from clearance.policies import load_controller
from clearance.stats import BayesianRule
from tests.cli.helpers import assert_decided, assert_one_line_error, run_process
from tests.requires import requires

pytestmark = requires("ray")


@pytest.fixture(scope="module")
def local_runs(tmp_path_factory):
    """The local campaigns the Ray ones are compared with, run before Ray starts in this process:
    forking workers from a process that runs Ray's (gRPC) threads can crash them (a SIGSEGV in a
    worker, seen once in four suite runs)."""
    path = tmp_path_factory.mktemp("local")
    fixed = run_campaign(settings(path, "local.sqlite", fixed=True, workers=2)).payload
    sequential = run_campaign(settings(path, "l.sqlite", workers=2)).payload
    return path, fixed, sequential


@pytest.fixture(scope="module")
def local_ray(local_runs):
    import ray

    from clearance.rollout.ray_backend import RayBackend

    ray.init(address="local", num_cpus=2, include_dashboard=False, logging_level="ERROR", log_to_driver=False)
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
                            ledger=tmp_path / name, allow_no_approval=True, **kw)


@pytest.mark.slow
def test_ray_and_local_ledgers_agree_row_by_row(tmp_path, local_runs, local_ray):
    local, a, _ = local_runs
    b = run_campaign(settings(tmp_path, "ray.sqlite", fixed=True, backend=local_ray)).payload
    assert rows(local / "local.sqlite") == rows(tmp_path / "ray.sqlite")
    assert a["decision"] == b["decision"] and a["successes"] == b["successes"]


@pytest.mark.slow
def test_ray_sequential_stops_and_decides_like_local(tmp_path, local_runs, local_ray):
    _, _, a = local_runs
    b = run_campaign(settings(tmp_path, "r.sqlite", backend=local_ray)).payload
    assert (a["decision"], a["stopping_time"], a["successes"]) == (b["decision"], b["stopping_time"], b["successes"])


def test_unreachable_address_is_one_line(tmp_path):
    proc = run_process("validate", "--controller", "tuned-heuristic", "--backend", "ray", "--address", "127.0.0.1:1",
                   "--max-rollouts", "5", "--allow-no-approval", "--min-rollouts", "5", "--quiet", timeout=180,
                   env={"RAY_gcs_rpc_server_connect_timeout_s": "3"})
    assert_one_line_error(proc, 2, "expected a reachable Ray cluster at 127.0.0.1:1")


def test_address_without_ray_backend():
    assert_one_line_error(run_process("validate", "--controller", "tuned-heuristic", "--address", "auto"), 2,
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
                rule=BayesianRule(min_rollouts=10, max_rollouts=24), master_seed=3, fixed=True, allow_no_approval=True)
    run_campaign(CampaignSettings(controller=dying, backend=local_ray, ledger=tmp_path / "ray.sqlite", **base))
    assert not flag.exists(), "the fault was never triggered"
    run_campaign(CampaignSettings(controller=calm, workers=1, ledger=tmp_path / "local.sqlite", **base))
    assert rows(tmp_path / "ray.sqlite") == rows(tmp_path / "local.sqlite")


@pytest.fixture
def stale_cluster(monkeypatch):
    """A ``ray_current_cluster`` file naming a head that died without ``ray stop``: a closed port.

    A short directory under /tmp, not tmp_path: Ray's session sockets must fit AF_UNIX's 107 bytes.
    """
    import shutil
    import socket
    import tempfile
    from pathlib import Path

    root = Path(tempfile.mkdtemp(prefix="rt", dir="/tmp"))
    with socket.socket() as s:  # bind then close: nothing listens on this port afterwards
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    (root / "ray").mkdir()
    (root / "ray" / "ray_current_cluster").write_text(f"127.0.0.1:{port}\n")
    monkeypatch.setenv("RAY_TMPDIR", str(root))
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    yield root, f"127.0.0.1:{port}"
    shutil.rmtree(root, ignore_errors=True)


def test_address_resolution_order(stale_cluster, monkeypatch):
    from clearance.rollout.ray_backend import resolve_address

    root, stale = stale_cluster
    assert resolve_address(None) == ("local", "default")  # never the stale file
    address, source = resolve_address("auto")
    assert address == stale and "--address auto" in source and str(root) in source
    monkeypatch.setenv("RAY_ADDRESS", "10.1.2.3:6379")
    assert resolve_address(None) == ("10.1.2.3:6379", "RAY_ADDRESS")
    assert resolve_address("127.0.0.1:7000") == ("127.0.0.1:7000", "--address")
    monkeypatch.setenv("RAY_ADDRESS", "auto")
    assert resolve_address(None)[0] == stale


def test_auto_without_a_cluster_file_is_refused(monkeypatch, tmp_path):
    from clearance.errors import InvalidInputError
    from clearance.rollout.ray_backend import resolve_address

    monkeypatch.setenv("RAY_TMPDIR", str(tmp_path))
    with pytest.raises(InvalidInputError, match="expected a running Ray cluster for --address auto"):
        resolve_address("auto")


@pytest.mark.slow
def test_stale_cluster_file_starts_a_private_ray_and_auto_is_refused_at_once(stale_cluster):
    import os
    import time

    root, stale = stale_cluster
    env = {"RAY_TMPDIR": str(root)}
    base = ("validate", "--controller", "tuned-heuristic", "--backend", "ray", "--fixed", "--max-rollouts", "8", "--allow-no-approval",
            "--min-rollouts", "8", "--workers", "1", "--quiet")
    t0 = time.monotonic()
    proc = run_process(*base, "--address", "auto", timeout=60, env=env)
    assert_one_line_error(proc, 2, f"a reachable Ray cluster at {stale}", "--address auto", "ray_current_cluster")
    assert time.monotonic() - t0 < 30
    environ = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    proc = run_process(*base, timeout=240, env={**environ, **env})
    assert_decided(proc)
    assert "Traceback" not in proc.stderr


@pytest.mark.slow
def test_stall_timeout_applies_on_ray(tmp_path, local_ray):
    import os
    import time

    from clearance.errors import RuntimeFailure
    from clearance.policies.base import LoadedController
    from clearance.rollout.ray_backend import RayBackend
    from tests.hardening.crashing_controllers import HangsInRayWorker

    d = get_domain()
    stuck = LoadedController(HangsInRayWorker(os.getpid()), "stuck", "2" * 64, "x", "builtin")
    s = CampaignSettings(domain=d, controller=stuck, conditions=load_conditions(d, "paper"), spec=d.default_spec(),
                         rule=BayesianRule(min_rollouts=10, max_rollouts=24), master_seed=3, fixed=True, allow_no_approval=True,
                         backend=RayBackend(chunk_size=4, stall_timeout=3), ledger=tmp_path / "stuck.sqlite")
    t0 = time.monotonic()
    with pytest.raises(RuntimeFailure, match="no chunk finished for 3 s"):
        run_campaign(s)
    assert time.monotonic() - t0 < 30


def test_a_search_runs_on_ray_row_for_row_as_locally(local_ray):
    from clearance.conditions import Uniform
    from clearance.domains import get_domain, load_conditions
    from clearance.policies import load_controller
    from clearance.search.falsify import falsify
    from clearance.search.runner import SearchSettings

    domain = get_domain("calibration")
    g = load_conditions(domain, "p0.95")
    g = type(g)(g.name, {**g.marginals, "capability": Uniform(0.9, 1.0)})
    controller = load_controller("candidate-1", domain)
    runs = [falsify(SearchSettings(domain=domain, controller=controller, conditions=g, spec=domain.default_spec(),
                                   master_seed=7, backend=backend, workers=1), budget=100)
            for backend in (None, local_ray)]
    assert [(r.conditions, r.record, r.seed) for r in runs[0].results] == \
        [(r.conditions, r.record, r.seed) for r in runs[1].results]


def test_rows_allocated_to_regimes_on_ray_are_the_local_ones(tmp_path, local_ray):
    """A campaign allocating its rows to the least settled regimes runs block by block on any
    backend: each block's components travel with its task, and Ray's rows are the local ones."""
    from dataclasses import replace

    from clearance.conditions import ConditionDistribution, Fixed
    from clearance.conditions.mixture import Mixture
    from clearance.rollout.regimes import RegimeComponents

    d = get_domain("calibration")
    base = load_conditions(d, "p0.95")
    parts = [ConditionDistribution(f"p{p}", {**base.marginals, "capability": Fixed(p)}) for p in (0.85, 0.99, 0.99)]
    g = Mixture.of("unfit", parts, [0.2, 0.4, 0.4], ["unfit", "fit a", "fit b"])
    s = CampaignSettings(domain=d, controller=load_controller("candidate-1", d), conditions=g, spec=d.default_spec(),
                         rule=BayesianRule(max_rollouts=80), master_seed=5, ledger=tmp_path / "local.sqlite",
                         allow_no_approval=True, regimes=RegimeComponents(), regime_allocation="least-settled",
                         workers=1)
    a = run_campaign(s).result
    b = run_campaign(replace(s, ledger=tmp_path / "ray.sqlite", backend=local_ray)).result
    assert rows(tmp_path / "local.sqlite") == rows(tmp_path / "ray.sqlite")
    assert (a.decision, a.trials) == (b.decision, b.trials)


def test_the_notice_on_ray_says_what_runs_boxed_there(tmp_path, local_ray):
    """A user-code controller runs in its box on a Ray node too (its worker forks its controller
    process there); a plug-in domain's code runs in Ray's worker itself, unboxed."""
    from clearance.domains import get_domain
    from clearance.policies import load_controller

    d = get_domain()
    module = load_controller("tests.policies.user_controllers:steady", d)
    s = settings(tmp_path, "n.sqlite", backend=local_ray)
    assert s.isolation_notice() is None  # a built-in controller on a built-in domain: no user code
    assert "in its box on Ray's nodes" in CampaignSettings(**{**s.__dict__, "controller": module}).isolation_notice()
    assert CampaignSettings(**{**s.__dict__, "controller": module, "require_isolation": True}).isolation_notice() is None
    plugin = get_domain("examples.pendulum_domain:make_domain")
    on_plugin = CampaignSettings(domain=plugin, controller=load_controller("energy-pd", plugin),
                                 conditions=load_conditions(plugin, sorted(plugin.presets())[0]),
                                 spec=plugin.default_spec(), rule=BayesianRule(max_rollouts=60), backend=local_ray)
    assert "a plug-in domain's in a boxed child of Ray's worker" in on_plugin.isolation_notice()


@pytest.mark.slow
def test_a_plug_in_domain_runs_boxed_on_ray_row_for_row_as_locally(tmp_path, local_ray):
    """Its code runs in a boxed child of the Ray worker (results back as JSON), each node's box is
    returned with its chunk, and --require-isolation on Ray checks it instead of refusing Ray."""
    from clearance._child import box_isolation

    plugin = get_domain("examples.pendulum_domain:make_domain")
    base = dict(domain=plugin, controller=load_controller("energy-pd", plugin),
                conditions=load_conditions(plugin, sorted(plugin.presets())[0]), spec=plugin.default_spec(),
                rule=BayesianRule(min_rollouts=8, max_rollouts=12), master_seed=5, allow_no_approval=True, workers=2)
    local = run_campaign(CampaignSettings(**base, ledger=tmp_path / "local.db")).payload
    if not box_isolation().complete:
        pytest.skip("this kernel gives user code a partial box: --require-isolation refuses it (tested below)")
    from clearance.rollout.ray_backend import RayBackend

    checking = RayBackend(chunk_size=4)  # its own: --require-isolation sets the backend's check
    on_ray = run_campaign(CampaignSettings(**base, ledger=tmp_path / "ray.db", backend=checking,
                                           require_isolation=True)).payload
    assert checking.require_isolation
    assert rows(tmp_path / "ray.db") == rows(tmp_path / "local.db")
    assert on_ray["decision"] == local["decision"]


def test_a_node_whose_box_is_partial_is_refused_on_ray():
    from clearance._box import Isolation
    from clearance.errors import IsolationError
    from clearance.rollout.ray_backend import check_node_box

    partial = Isolation(False, 0, False, True, False, ("namespaces (EPERM: a container refuses unshare)",))
    check_node_box(None)  # a chunk without user code: nothing to check
    with pytest.raises(IsolationError, match="node 'worker-3'.*a container refuses unshare"):
        check_node_box({**partial.to_json(), "node": "worker-3"})
