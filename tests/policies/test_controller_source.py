"""The --controller grammar is parsed once (issue 32): ``ControllerSource.parse`` says what a
source names, and the loader, the action-space lookup and the user-code check all read it —
so they cannot disagree (``onnx:model.zip`` was an ONNX model to the user-code check and an
SB3 zip to the loader)."""

from pathlib import Path

import pytest

from clearance.domains import get_domain
from clearance.errors import ControllerLoadError
from clearance.policies.loader import controller_space, load_controller_here
from clearance.policies.source import ControllerSource, runs_user_code

ROOT = Path(__file__).resolve().parents[2]
ZIP = ROOT / "tests" / "fixtures" / "checkpoints" / "dqn-relu.zip"
RUN = ROOT / "models" / "zoo" / "tqc" / "Pendulum-v1_1"
DEMO = ROOT / "src" / "clearance" / "demo" / "ppo-4M"


@pytest.mark.parametrize("text, kind, path", [
    ("heuristic", "builtin", None),
    (f"sb3:{ZIP}", "sb3", ZIP),
    (str(ZIP), "sb3", ZIP),
    ("onnx:model.onnx", "onnx", Path("model.onnx")),
    ("model.onnx", "onnx", Path("model.onnx")),
    ("onnx:model.zip", "onnx", Path("model.zip")),  # the prefix says it, whatever the suffix
    ("sb3:weights.onnx", "sb3", Path("weights.onnx")),
    (str(RUN), "zoo_run", RUN),
    (str(DEMO), "exported", DEMO),
    ("tests.policies.user_controllers:Hover", "module", None),
])
def test_each_source_names_one_kind(text, kind, path):
    parsed = ControllerSource.parse(text, get_domain().builtin_controllers())
    assert (parsed.kind, parsed.path) == (kind, path)


def test_a_built_in_name_is_the_built_in_whatever_else_it_could_read_as(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "heuristic").mkdir()  # a folder of the same name in the working directory
    assert ControllerSource.parse("heuristic", ["heuristic"]).kind == "builtin"
    assert ControllerSource.parse("heuristic").kind == "exported"  # without the domain's names: the folder


@pytest.mark.parametrize("text", ["", "no-such-thing", "./missing-folder"])
def test_a_source_that_names_nothing_is_one_line(text):
    with pytest.raises(ControllerLoadError, match="expected a (built-in controller|controller specification)"):
        ControllerSource.parse(text, ["heuristic"])


@pytest.mark.parametrize("text, trusted, untrusted", [
    ("heuristic", False, False),
    (f"sb3:{ZIP}", True, False),  # SB3's own unpickling only under --trust-model-code
    (str(RUN), True, False),
    (str(DEMO), False, False),
    ("onnx:model.onnx", True, True),  # onnxruntime on an untrusted file, always in a child
    ("pkg.mod:make", True, True),
    ("no-such-thing", False, False),  # names nothing: runs nothing (the load says why)
])
def test_what_runs_user_code(text, trusted, untrusted):
    assert (runs_user_code(text, True), runs_user_code(text, False)) == (trusted, untrusted)


def test_the_loader_and_the_space_lookup_read_the_same_parse(tmp_path):
    domain = get_domain("lunar-lander-discrete")
    assert controller_space(f"sb3:{ZIP}", domain) == {"kind": "discrete", "n": 4, "dim": 0}
    assert load_controller_here(f"sb3:{ZIP}", domain).kind == "sb3"
    fake = tmp_path / "model.zip"
    fake.write_bytes(b"not onnx either")
    with pytest.raises(ControllerLoadError, match="ONNX"):  # onnx: is ONNX to the loader too, not an SB3 zip
        load_controller_here(f"onnx:{fake}", domain)


def test_the_run_folder_inference_reads_the_same_parse():
    from clearance.runs.run_domain import domain_of_source

    assert domain_of_source(str(RUN)) == "gym:Pendulum-v1"  # a zoo run: the env it was trained on
    assert domain_of_source(f"onnx:{ZIP}") is None  # ONNX by its prefix, never read as an SB3 zip
    assert domain_of_source("no-such-thing") is None
