"""One input policy for every file clearance reads as text: regular files only, a size cap, and
YAML whose aliases and nesting are bounded — a FIFO, /dev/zero, a billion laughs or a 200k-deep
document is one line and exit 2, never a hang, a memory blow-up or an internal error."""

import os
import time

import pytest

from tests.cli.helpers import assert_one_line_error, run_cli, run_process

BILLION_LAUGHS = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join(['*' + chr(97 + i)] * 10)}]\n" for i in range(8))


@pytest.fixture()
def fifo(tmp_path):
    path = tmp_path / "pipe"
    os.mkfifo(path)
    return path


@pytest.mark.parametrize("cmd", [["oc", "--p", "0.9", "--rule-file"], ["validate", "--controller", "tuned-heuristic",
                                                                         "--spec"],
                                 ["sequential", "--outcomes-file"], ["validate", "--controller", "tuned-heuristic",
                                                                     "--conditions"]])
def test_a_fifo_is_refused_at_once(fifo, cmd):
    t0 = time.perf_counter()
    assert_one_line_error(run_process(*cmd, str(fifo), timeout=30), 2, "a regular file", "FIFO")
    assert time.perf_counter() - t0 < 20


@pytest.mark.parametrize("device", ["/dev/zero", "/dev/null"])
def test_a_device_is_refused(device):
    if not os.path.exists(device):
        pytest.skip(f"no {device}")
    assert_one_line_error(run_process("oc", "--p", "0.9", "--rule-file", device, timeout=30), 2, "character device")
    assert_one_line_error(run_process("sequential", "--outcomes-file", device, timeout=30), 2, "character device")


def test_an_oversized_file_is_refused_before_it_is_read(tmp_path):
    big = tmp_path / "outcomes.txt"
    with open(big, "wb") as fh:
        fh.truncate(17 * 2**20)  # sparse: 17 MiB of zeros
    assert_one_line_error(run_cli("sequential", "--outcomes-file", str(big)), 2, "at most 16,777,216 bytes")


def test_a_directory_and_bad_text_are_one_line(tmp_path):
    assert_one_line_error(run_cli("oc", "--p", "0.9", "--rule-file", str(tmp_path)), 2, "directory")
    bad = tmp_path / "r.toml"
    bad.write_bytes(b"rule = \"bayes\"\n\xff\xfe")
    assert_one_line_error(run_cli("oc", "--p", "0.9", "--rule-file", str(bad)), 2, "UTF-8")


def test_a_rule_name_that_is_not_a_string_is_one_line(tmp_path):
    f = tmp_path / "r.toml"
    f.write_text('rule = ["bayes"]\n')
    assert_one_line_error(run_cli("oc", "--p", "0.9", "--rule-file", str(f)), 2, "rule = a name among")


def _zoo_folder(tmp_path, config_text):
    """An RL Zoo run folder around a real exported checkpoint, with the given config.yml."""
    import shutil
    from pathlib import Path

    models = Path(__file__).resolve().parents[2] / "models"
    run = tmp_path / "ppo" / "LunarLanderContinuous-v3_1"
    run.mkdir(parents=True)
    shutil.copy(models / "ppo-1M.zip", run / "LunarLanderContinuous-v3.zip")
    (run / "LunarLanderContinuous-v3").mkdir()
    (run / "LunarLanderContinuous-v3" / "config.yml").write_text(config_text)
    return run


def test_a_billion_laughs_config_is_refused_fast(tmp_path):
    run = _zoo_folder(tmp_path, BILLION_LAUGHS)
    t0 = time.perf_counter()
    assert_one_line_error(run_process("validate", "--controller", str(run), "--max-rollouts", "1", "--allow-no-approval", "--min-rollouts", "1",
                                  timeout=60), 2, "aliases are expanded")
    assert time.perf_counter() - t0 < 30


def test_a_deeply_nested_config_is_refused(tmp_path):
    run = _zoo_folder(tmp_path, "a: " + "[" * 200_000 + "]" * 200_000 + "\n")
    assert_one_line_error(run_process("validate", "--controller", str(run), "--max-rollouts", "1", "--allow-no-approval", "--min-rollouts", "1",
                                  timeout=60), 2, "nested at most 64 deep")
