import json
import os
import shutil
from pathlib import Path

import pytest

from tests.cli.helpers import assert_matches_output_schema, assert_one_line_error, run_cli, run_json
from tests.requires import requires

ARTIFACTS = Path(__file__).resolve().parents[2] / "test-artifacts"
pytestmark = requires("stable_baselines3")


@pytest.fixture(scope="module")
def tiny_zoo(tmp_path_factory):
    from clearance.train.runner import TrainConfig, train

    out = tmp_path_factory.mktemp("zoo")
    train(TrainConfig(algo="ppo", timesteps=2048, checkpoint_every=1024, conditions="paper", seed=0, out=out,
                      n_envs=2, hyperparameters={"n_steps": 256}, snapshot_every=10**9), show_progress=False)
    return out


#: The quick study at the suite's sizes: every section runs (an estimate of 300 rollouts still adapts
#: and estimates, 8 Saltelli rows still give indices), at about 2/3 of the quick study's rollouts.
QUICK_STUDY = ("--quick", "--reference-rollouts", "40", "--shift-rollouts", "50", "--estimate-budget", "300",
               "--sensitivity-samples", "8")


@pytest.fixture(scope="module")
def quick_study(tiny_zoo, tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    code, payload = run_json("study", *QUICK_STUDY, "--zoo", str(tiny_zoo), "--out", str(out), timeout=600)
    assert code == 0
    return out, payload


def test_study_writes_the_paper_outputs(quick_study):
    assert_matches_output_schema(quick_study[1])
    out, payload = quick_study
    for t in ("validation_parameters", "safety_thresholds", "sequential_outcomes", "training_progression_summary",
              "operating_characteristics", "failure_attribution", "distribution_shift", "reweighting", "ranking",
              "falsification", "sensitivity"):
        for ext in ("md", "csv", "tex"):
            assert (out / "tables" / f"{t}.{ext}").is_file(), (t, ext)
    for f in ("posterior_evolution", "reward_vs_safety", "approval_boundary", "training_progression",
              "operating_characteristics"):
        assert (out / "figures" / f"{f}.png").stat().st_size > 1000
        assert (out / "figures" / f"{f}.svg").is_file()
    readme = (out / "README.md").read_text()
    assert "What matched the paper and what did not" in readme
    assert (out / "index.html").is_file() and len(payload["controllers"]) == 3
    assert "tuned-heuristic" in payload["controllers"] and payload["strongest"] != "tuned-heuristic"
    summary = json.loads((out / "study.json").read_text())
    assert summary["strongest"] in payload["controllers"]


def test_study_is_incremental(quick_study, tiny_zoo):
    out, _ = quick_study
    from clearance.evidence import Ledger

    with Ledger(out / "ledger.sqlite", create=False) as led:
        before = led.campaigns()
    searches = [c for c in before if c.is_search]
    # The falsification section: a falsify and two estimate searches (over ζ, over the per-step
    # nuisance) per target (the baseline and the strongest of the run) and the baseline's sensitivity
    # design, each recorded as what it is.
    assert {c.mode for c in searches} == {"falsify", "estimate", "sensitivity"} and len(searches) == 7
    assert sorted(c.rule.get("method") for c in searches if c.mode == "estimate") == ["is-ce", "is-ce", "sis-ce",
                                                                                      "sis-ce"]
    rendered = {p.relative_to(out): p.read_bytes() for p in sorted(out.rglob("*"))
                if p.suffix in (".md", ".csv", ".tex", ".html") and p.is_file()}
    # Re-rendered from its ledger (nothing runs again), in one process where the first run wrote its
    # reports in two: the same tables, README and reports, byte for byte.
    code, payload = run_json("study", *QUICK_STUDY, "--zoo", str(tiny_zoo), "--out", str(out), "--workers", "1",
                             timeout=600)
    assert code == 0
    again = {p.relative_to(out): p.read_bytes() for p in sorted(out.rglob("*"))
             if p.suffix in (".md", ".csv", ".tex", ".html") and p.is_file()}
    assert len(rendered) > 30 and again.keys() == rendered.keys() and len([k for k in rendered if k.parts[0] == "reports"]) == 3
    assert [k for k in rendered if again[k] != rendered[k]] == []
    with Ledger(out / "ledger.sqlite", create=False) as led:
        # (2 checkpoints + the tuned-heuristic baseline) × 3 campaigns + 1 strongest × 3 presets +
        # the falsification section's searches and stress campaigns, none duplicated by the second run
        assert len(led.campaigns()) == len(before) >= 12 + 7


def test_report_and_replay(quick_study, tmp_path):
    out, _ = quick_study
    ledger = out / "ledger.sqlite"
    code, payload = run_json("report", str(ledger), "--campaign", "2", "--out", str(tmp_path / "r.html"))
    assert code == 0
    text = (tmp_path / "r.html").read_text()
    assert "data:image/png;base64," in text and "Failed rollouts" in text
    code, rep = run_json("replay", str(ledger), "--campaign", "2", "--index", "3", "--out", str(tmp_path / "r.gif"))
    assert code == 0 and rep["matches"] and (tmp_path / "r.gif").stat().st_size > 1000
    assert_one_line_error(run_cli("replay", str(ledger), "--campaign", "2", "--index", "5000"), 2,
                          "expected a rollout index of campaign 2")
    assert_one_line_error(run_cli("report", str(ledger), "--campaign", "99", "--out", str(tmp_path / "x.html")), 2,
                          "expected a campaign id among")


def test_study_runs_under_a_boundary_table(tiny_zoo, tmp_path):
    """`study --rule-file` with `clearance design --family optimal`'s file: every campaign is decided
    by the table, and the study says which rule it ran."""
    from clearance.rulefile import rule_file_text
    from clearance.stats import optimal_test

    table = optimal_test(max_rollouts=171).rule
    rule_file = tmp_path / "optimal.toml"
    rule_file.write_text(rule_file_text(table))
    out = tmp_path / "study"
    # The searches' sections and the baseline are the quick study's test (above): here only the
    # zoo's campaigns, which the table decides.
    code, payload = run_json("study", "--zoo", str(tiny_zoo), "--out", str(out), "--quick", "--rule-file",
                             str(rule_file), "--reference-rollouts", "40", "--shift-rollouts", "50",
                             "--falsify-budget", "0", "--sensitivity-samples", "0", "--baseline", timeout=600)
    assert code == 0, payload
    assert "boundary table" in (out / "tables" / "validation_parameters.md").read_text()
    assert payload["sequential_outcomes"] and all(r["decision"] in ("approve", "reject")
                                                  for r in payload["sequential_outcomes"])  # the table closes at N
    from clearance.evidence import Ledger

    with Ledger(out / "ledger.sqlite", create=False) as led:
        sequential = [c for c in led.campaigns() if c.mode == "sequential"]
        assert sequential and all(c.rule["rule"] == "boundary" for c in sequential)
        for c in sequential:
            s = c.summary
            assert s["decision"] == table.decide(s["successes"], s["trials"]).value != "continue"


def test_report_escapes_user_strings(tmp_path):
    from clearance.campaign import CampaignSettings, run_campaign
    from clearance.domains import get_domain, load_conditions
    from clearance.domains.lunar_lander.heuristics import TunedHeuristicController
    from clearance.policies.base import LoadedController
    from clearance.report.html import write_report
    from clearance.stats import BayesianRule

    d = get_domain()
    evil = LoadedController(TunedHeuristicController(), "<script>alert(1)</script>", "0" * 64, "<img src=x onerror=1>",
                            "builtin")
    run_campaign(CampaignSettings(domain=d, controller=evil, conditions=load_conditions(d, "paper"), spec=d.default_spec(),
                                  rule=BayesianRule(min_rollouts=3, max_rollouts=6), ledger=tmp_path / "l.sqlite", allow_no_approval=True,
                                  workers=1))
    text = write_report(tmp_path / "l.sqlite", tmp_path / "r.html").read_text()
    assert "<script>" not in text and "&lt;script&gt;alert(1)&lt;/script&gt;" in text
    assert "<img src=x" not in text


def test_study_bad_input(tmp_path):
    assert_one_line_error(run_cli("study", "--zoo", str(tmp_path), "--out", str(tmp_path / "s"), "--shift-rollouts",
                                  "0"), 2, "expected --shift-rollouts ≥ 1, got 0")
    assert_one_line_error(run_cli("study", "--zoo", str(tmp_path / "none"), "--out", str(tmp_path / "s")), 2,
                          "expected a zoo directory")
    empty = tmp_path / "empty"
    empty.mkdir()
    assert_one_line_error(run_cli("study", "--zoo", str(empty), "--out", str(tmp_path / "s")), 2,
                          "expected a zoo with manifest.json")
    (empty / "manifest.json").write_text(json.dumps({"format": "clearance-zoo", "runs": {}, "controllers": []}))
    assert_one_line_error(run_cli("study", "--zoo", str(empty), "--out", str(tmp_path / "s")), 2,
                          "expected a zoo with at least one checkpoint")
    (empty / "manifest.json").write_text(json.dumps({"format": "clearance-zoo", "runs": {}, "controllers": [
        {"name": "PPO-1M", "dir": "ppo-1M", "algo": "ppo", "timesteps": 1}]}))
    assert_one_line_error(run_cli("study", "--zoo", str(empty), "--out", str(tmp_path / "s")), 2,
                          "zoo entry PPO-1M")
    not_ledger = tmp_path / "x.sqlite"
    not_ledger.write_text("hello")
    assert_one_line_error(run_cli("report", str(not_ledger), "--out", str(tmp_path / "r.html")), 2, "not SQLite")


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(os.environ.get("CI") is None and _chromium() is None, reason="chromium not installed")
def test_reports_render_in_a_real_browser(quick_study):
    from playwright.sync_api import sync_playwright

    out, _ = quick_study
    ARTIFACTS.mkdir(exist_ok=True)
    pages = [out / "index.html", out / "reports" / sorted(os.listdir(out / "reports"))[0]]
    flags = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
             "--disable-component-update", "--disable-sync"]
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=_chromium(), args=flags, headless=True)
        for path in pages:
            page = browser.new_page(viewport={"width": 1200, "height": 1600})
            errors = []
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            page.goto(path.as_uri())
            page.wait_for_load_state("load")
            images = page.eval_on_selector_all("img", "els => els.map(e => [e.complete, e.naturalWidth])")
            assert images, f"no images in {path.name}"
            assert all(complete and width > 0 for complete, width in images), (path.name, images)
            assert errors == [], errors
            page.screenshot(path=str(ARTIFACTS / f"{path.stem}.png"), full_page=True)
        browser.close()
