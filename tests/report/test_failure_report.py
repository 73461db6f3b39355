"""Where and why a controller fails: the analysis rows, and the report of a rejected PPO in a browser."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from clearance.evidence.records import RolloutResult
from clearance.study import failures
from tests.cli.helpers import run_cli, run_json

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "test-artifacts"


def _synthetic(n: int = 400) -> list[RolloutResult]:
    """Pitch fails only in strong wind; gravity varies but does not matter."""
    rng = np.random.default_rng(0)
    out = []
    for i in range(n):
        wind, gravity = float(rng.uniform(0, 8)), float(rng.uniform(-11, -9))
        pitch_ok = not (wind > 6 and rng.random() < 0.8)
        flags = {"pitch": pitch_ok, "position": True}
        out.append(RolloutResult(i, i, {"wind_power": wind, "gravity": gravity, "enable_wind": True},
                                 {"theta": 0.05 if pitch_ok else 0.3, "x": 0.0}, flags, pitch_ok, 200.0, 300, "rest",
                                 0.01))
    return out


def test_failures_are_attributed_to_the_parameter_that_causes_them():
    results = _synthetic()
    rows = failures.failure_concentration(results)
    assert [r["constraint"] for r in rows] == ["pitch"]  # position never fails
    assert rows[0]["parameter"] == "wind_power" and rows[0]["shift (sd)"] > 1.0
    assert failures.most_influential(results)[0] == "wind_power"
    bins = failures.safe_rate_by_parameter(results, 0.95)["wind_power"]
    assert bins[-1]["mean"] < 0.5 < bins[0]["mean"] and bins[0]["failures"] == 0
    assert sum(b["n"] for b in bins) == len(results)
    m = failures.failure_map(results, "wind_power", "gravity")
    assert sum(map(sum, m["failures"])) == sum(not r.safe for r in results)
    assert set(failures.varying_parameters(results)) == {"wind_power", "gravity"}


def test_failed_rows_name_the_measured_value_the_limit_and_the_replay_command():
    results = _synthetic(50)
    spec = {"constraints": [{"name": "pitch", "quantity": "theta", "abs_max": 0.1}, {"name": "position",
                                                                                     "quantity": "x", "abs_max": 0.2}]}
    rows = failures.failed_rollout_rows(results, spec, "l.sqlite", 3, limit=5)
    assert rows and all("pitch: theta = 0.3, needs |theta| ≤ 0.1" == r["failed constraints"] for r in rows)
    assert rows[0]["replay"] == f"clearance replay l.sqlite --campaign 3 --index {rows[0]['index']} --out rollout-{rows[0]['index']}.gif"
    assert "wind_power" in rows[0]["conditions ζ"] and "enable_wind" not in rows[0]["conditions ζ"]


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def rejected_ppo_report(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("failreport")
    ledger = out / "l.sqlite"
    proc = run_cli("validate", "--controller", str(ROOT / "models" / "ppo-4M"), "--conditions", "paper", "--fixed",
                   "--max-rollouts", "60", "--min-rollouts", "30", "--ledger", str(ledger), "--quiet")
    assert proc.returncode == 1, proc.stderr  # PPO-4M lands safely ~30 % of the time: a reject
    code, _ = run_json("report", str(ledger), "--out", str(out / "report.html"), "--stills", "2")
    assert code == 0
    return out / "report.html"


def test_the_report_of_a_reject_says_where_failures_happen(rejected_ppo_report):
    text = rejected_ppo_report.read_text()
    for wanted in ("REJECT", "Where failures happen", "the parameter its failures concentrate in", "conditions ζ",
                   "wind_power", "clearance replay", "needs |", "its last frame",
                   "Operating-condition distribution", "approve would need ≥"):
        assert wanted in text, wanted
    assert "<pre>" not in text  # the distribution is a table, not a JSON dump


@pytest.mark.skipif(os.environ.get("CI") is None and _chromium() is None, reason="chromium not installed")
def test_the_failure_report_renders_in_a_real_browser(rejected_ppo_report):
    from playwright.sync_api import sync_playwright

    ARTIFACTS.mkdir(exist_ok=True)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=_chromium(), args=["--no-sandbox", "--disable-gpu"], headless=True)
        page = browser.new_page(viewport={"width": 1200, "height": 1600})
        errors: list[str] = []
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        page.goto(rejected_ppo_report.as_uri())
        page.wait_for_load_state("load")
        images = page.eval_on_selector_all("img", "els => els.map(e => [e.alt, e.complete, e.naturalWidth])")
        alts = {alt for alt, ok, width in images if ok and width > 0}
        assert {"safe rate by operating condition", "failure map"} <= alts, images
        assert sum(1 for alt in alts if alt.startswith("rollout ")) == 2
        heading = page.locator("h2", has_text="Where failures happen")
        assert heading.count() == 1
        assert errors == []
        page.screenshot(path=str(ARTIFACTS / "failure-report.png"), full_page=True)
        browser.close()
