"""``policies/torch_archive.py`` against torch itself: the same arrays, bit for bit, for every
committed SB3 zip and for archives torch writes with every layout a tensor can have; anything
else is left to ``torch.load(weights_only=True)``."""

from __future__ import annotations

import io
import pickle
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from clearance.policies.torch_archive import NotTheFastPath, read_state_dict
from tests.requires import requires

pytestmark = requires("torch")
ROOT = Path(__file__).resolve().parents[2]
ZIPS = sorted(p for where in ("tests/fixtures", "examples", "models", "src/clearance/demo")
              for p in (ROOT / where).rglob("*.zip") if "policy.pth" in zipfile.ZipFile(p).namelist())


def _torch_arrays(raw: bytes) -> dict[str, np.ndarray]:
    import torch

    state = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    return {k: v.detach().cpu().double().numpy() for k, v in state.items() if hasattr(v, "detach")}


def _same(ours: dict[str, np.ndarray], theirs: dict[str, np.ndarray]) -> bool:
    return list(ours) == list(theirs) and all(
        ours[k].dtype == theirs[k].dtype and ours[k].shape == theirs[k].shape and ours[k].tobytes() == theirs[k].tobytes()
        for k in ours)


def test_every_committed_sb3_zip_reads_as_torch_reads_it():
    assert len(ZIPS) >= 40
    for path in ZIPS:
        raw = zipfile.ZipFile(path).read("policy.pth")
        assert _same(read_state_dict(raw), _torch_arrays(raw)), path


def _saved(obj, **kwargs) -> bytes:
    import torch

    buf = io.BytesIO()
    torch.save(obj, buf, **kwargs)
    return buf.getvalue()


def test_every_layout_a_saved_tensor_can_have():
    import torch

    g = torch.Generator().manual_seed(7)
    base = torch.randn(6, 5, generator=g)
    state = {
        "float": torch.randn(3, 4, generator=g), "double": torch.randn(2, dtype=torch.float64, generator=g),
        "half": torch.randn(5, generator=g).half(), "long": torch.arange(7), "int": torch.arange(4, dtype=torch.int32),
        "bool": torch.tensor([True, False, True]), "uint8": torch.arange(3, dtype=torch.uint8),
        "scalar": torch.tensor(2.5), "empty": torch.zeros(0, 3),
        "transposed": base.t(), "offset_slice": base[2:, 1:4], "strided": base[::2, ::3],
        "shares_storage": base, "parameter": torch.nn.Parameter(torch.randn(2, 2, generator=g)),
        "special": torch.tensor([float("nan"), float("inf"), -0.0, 1e-45]),
    }
    raw = _saved(state)
    ours = read_state_dict(raw)
    assert _same(ours, _torch_arrays(raw)) and set(ours) == set(state)
    linear = _saved(torch.nn.Sequential(torch.nn.Linear(3, 2), torch.nn.BatchNorm1d(2)).state_dict())
    assert _same(read_state_dict(linear), _torch_arrays(linear))  # num_batches_tracked: a long


def test_what_it_does_not_know_is_left_to_torch():
    import torch

    for raw in (_saved({"w": torch.ones(2)}, _use_new_zipfile_serialization=False),  # the pre-1.6 format
                _saved({"w": torch.ones(2, dtype=torch.bfloat16)}),  # no numpy dtype
                _saved({"w": torch.ones(2, dtype=torch.complex64)}),
                _deflated(_saved({"w": torch.zeros(4096)})),  # torch never compresses a member
                b"not an archive"):
        with pytest.raises(NotTheFastPath):
            read_state_dict(raw)


def _deflated(raw: bytes) -> bytes:
    archive, out = zipfile.ZipFile(io.BytesIO(raw)), io.BytesIO()
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as z:
        for name in archive.namelist():
            z.writestr(name, archive.read(name))
    return out.getvalue()


class _Runs:
    def __reduce__(self):
        return (print, ("ran",))


def test_a_pickle_naming_other_code_runs_nothing(capsys):
    import torch

    raw = _saved({"w": torch.ones(2)})
    archive = zipfile.ZipFile(io.BytesIO(raw))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as z:
        for name in archive.namelist():
            data = pickle.dumps({"w": _Runs()}, protocol=2) if name.endswith("data.pkl") else archive.read(name)
            z.writestr(name, data)
    with pytest.raises(NotTheFastPath, match="print"):
        read_state_dict(out.getvalue())
    assert "ran" not in capsys.readouterr().out


def test_reading_an_sb3_zip_imports_no_torch():
    zip_path = ROOT / "tests" / "fixtures" / "checkpoints" / "ppo-tanh.zip"
    code = ("import sys; from clearance.policies.sb3 import read_sb3_zip; "
            f"read_sb3_zip({str(zip_path)!r}); print('torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "False", out.stderr[-2000:]
