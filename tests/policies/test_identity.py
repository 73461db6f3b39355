"""A controller's identity covers which callable it is and every file it reads (issue 25, item 5)."""

import numpy as np
import pytest

from clearance.domains import get_domain
from clearance.errors import ControllerLoadError
from clearance.policies.loader import load_controller_here


@pytest.fixture(scope="module")
def lander():
    return get_domain("lunar-lander")


def test_two_factories_of_one_module_are_two_controllers(lander):
    dqn = load_controller_here("tests.policies.identity_adapters:dqn", lander)
    ppo = load_controller_here("tests.policies.identity_adapters:ppo", lander)
    assert dqn.options["identity"] == ppo.options["identity"] == "declared"
    assert dqn.sha256 != ppo.sha256


def test_clearance_identity_on_a_predict_object_is_honoured(lander):
    loaded = load_controller_here("tests.policies.identity_adapters:predictor", lander)
    plain = load_controller_here("tests.policies.identity_adapters:dqn", lander)
    assert loaded.options["identity"] == "declared" and loaded.sha256 != plain.sha256


# -- ONNX with external data, written as the protobuf onnx.save would (no onnx package needed) --
def _key(field, wire):
    return _varint(field << 3 | wire)


def _varint(n):
    out = b""
    while True:
        byte, n = n & 0x7F, n >> 7
        out += bytes([byte | (0x80 if n else 0)])
        if not n:
            return out


def _bytes(field, data):
    data = data.encode() if isinstance(data, str) else data
    return _key(field, 2) + _varint(len(data)) + data


def _int(field, n):
    return _key(field, 0) + _varint(n)


def _value_info(name, dims):
    shape = b"".join(_bytes(1, _int(1, d)) for d in dims)
    return _bytes(1, name) + _bytes(2, _bytes(1, _int(1, 1) + _bytes(2, shape)))


def write_external_onnx(folder, location="w.bin", weights=None):
    """Y = X @ W, X (1, 8) float32, W (8, 2) stored in ``location`` beside the model."""
    w = np.arange(16, dtype=np.float32).reshape(8, 2) / 16 if weights is None else weights
    (folder / "w.bin").write_bytes(w.tobytes())
    entry = lambda k, v: _bytes(13, _bytes(1, k) + _bytes(2, v))  # noqa: E731
    tensor = (_int(1, 8) + _int(1, 2) + _int(2, 1) + _bytes(8, "W") + entry("location", location)
              + entry("offset", "0") + entry("length", str(w.nbytes)) + _int(14, 1))
    node = _bytes(1, "X") + _bytes(1, "W") + _bytes(2, "Y") + _bytes(4, "MatMul")
    graph = (_bytes(1, node) + _bytes(2, "g") + _bytes(5, tensor) + _bytes(11, _value_info("X", [1, 8]))
             + _bytes(12, _value_info("Y", [1, 2])))
    model = _int(1, 8) + _bytes(8, _bytes(1, "") + _int(2, 17)) + _bytes(7, graph)
    path = folder / "policy.onnx"
    path.write_bytes(model)
    return path


def test_onnx_external_data_is_part_of_the_identity(tmp_path, lander):
    pytest.importorskip("onnxruntime")
    path = write_external_onnx(tmp_path)
    first = load_controller_here(f"onnx:{path}", lander)
    assert first.options["external_data"] == "w.bin"
    obs = np.ones((1, 8), dtype=np.float32)
    np.testing.assert_allclose(first.controller.act(obs), obs @ (np.arange(16).reshape(8, 2) / 16), rtol=1e-6)
    (tmp_path / "w.bin").write_bytes(np.zeros(16, np.float32).tobytes())  # the weights changed, the .onnx did not
    assert load_controller_here(f"onnx:{path}", lander).sha256 != first.sha256
    (tmp_path / "w.bin").unlink()
    with pytest.raises(ControllerLoadError, match="external-data file w.bin"):
        load_controller_here(f"onnx:{path}", lander)


def test_onnx_external_data_outside_the_models_folder_is_refused(tmp_path, lander):
    (tmp_path / "m").mkdir()
    path = write_external_onnx(tmp_path / "m", location="../w.bin")
    with pytest.raises(ControllerLoadError, match="inside the ONNX model's folder"):
        load_controller_here(f"onnx:{path}", lander)


def test_an_onnx_model_without_external_data_keeps_its_file_digest(lander):
    from pathlib import Path

    from clearance.policies.base import sha256_file

    fixture = Path(__file__).resolve().parents[1] / "fixtures" / "checkpoints" / "lander.onnx"
    assert load_controller_here(f"onnx:{fixture}", lander).sha256 == sha256_file(fixture)
