"""The tensors of a ``torch.save`` archive, read without torch.

``torch.save`` (torch ≥ 1.6) writes a zip: ``<name>/data.pkl``, a pickle whose tensors are
``torch._utils._rebuild_tensor_v2(storage, offset, size, stride, …)`` calls over storages kept
as persistent ids ``("storage", torch.FloatStorage, key, location, numel)``, each storage's
bytes in ``<name>/data/<key>``, and ``<name>/byteorder``. A SB3 ``policy.pth`` is a state dict
of such tensors. Reading it here keeps torch out of the deciding process (an import of ~1 s,
and every worker forked from that process heavier).

This is a fast path, never a second policy: anything it does not know — another global, a
storage type numpy has no dtype for, big-endian bytes, the pre-1.6 format — raises
:class:`NotTheFastPath`, and the caller hands the bytes to ``torch.load(weights_only=True)``,
which accepts or refuses them as before. The arrays are the tensors' ``.double()`` values,
bit for bit (``tests/policies/test_torch_archive.py`` checks every committed zip).
"""

from __future__ import annotations

import collections
import io
import pickle
import zipfile
from typing import Any

import numpy as np

__all__ = ["NotTheFastPath", "read_state_dict"]

#: torch's typed storage classes (as pickled) → numpy dtypes (little-endian).
_STORAGES = {
    "FloatStorage": "<f4", "DoubleStorage": "<f8", "HalfStorage": "<f2", "LongStorage": "<i8",
    "IntStorage": "<i4", "ShortStorage": "<i2", "CharStorage": "i1", "ByteStorage": "u1", "BoolStorage": "?",
}


class NotTheFastPath(Exception):
    """The archive holds something this reader does not know: torch.load decides instead."""


class _Storage:
    """Stands for ``torch.<name>Storage`` in the pickle: the dtype of its bytes."""

    def __init__(self, name: str) -> None:
        self.dtype = np.dtype(_STORAGES[name])


def _rebuild_tensor(storage: np.ndarray, offset: int, size: tuple[int, ...], stride: tuple[int, ...],
                    *_: Any) -> np.ndarray:
    if offset < 0 or len(size) != len(stride) or any(s < 0 for s in size) or any(s < 0 for s in stride):
        raise NotTheFastPath("a tensor's geometry")
    last = offset + sum((n - 1) * s for n, s in zip(size, stride)) if all(size) else offset - 1
    if last >= storage.size:
        raise NotTheFastPath("a tensor past its storage")
    item = storage.itemsize
    view = np.lib.stride_tricks.as_strided(storage[offset:], shape=size, strides=[s * item for s in stride])
    return np.array(view, dtype=np.float64)  # a copy: what .double().numpy() gives


def _rebuild_parameter(data: np.ndarray, *_: Any) -> np.ndarray:
    return data


class _Unpickler(pickle.Unpickler):
    def __init__(self, data: bytes, archive: zipfile.ZipFile, prefix: str) -> None:
        super().__init__(io.BytesIO(data))
        self.archive, self.prefix = archive, prefix

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) == ("collections", "OrderedDict"):
            return collections.OrderedDict
        if (module, name) == ("torch._utils", "_rebuild_tensor_v2"):
            return _rebuild_tensor
        if (module, name) == ("torch._utils", "_rebuild_parameter"):
            return _rebuild_parameter
        if module == "torch" and name in _STORAGES:
            return _Storage(name)
        raise NotTheFastPath(f"{module}.{name}")

    def persistent_load(self, pid: Any) -> np.ndarray:
        if not (isinstance(pid, tuple) and len(pid) == 5 and pid[0] == "storage" and isinstance(pid[1], _Storage)):
            raise NotTheFastPath("a persistent id")
        _, storage, key, _, numel = pid
        try:
            raw = self.archive.read(f"{self.prefix}/data/{key}")
        except KeyError:
            raise NotTheFastPath("a missing storage") from None
        if len(raw) != int(numel) * storage.dtype.itemsize:
            raise NotTheFastPath("a storage of another size")
        return np.frombuffer(raw, dtype=storage.dtype)


def read_state_dict(raw: bytes) -> dict[str, np.ndarray]:
    """The tensors of a state dict saved by ``torch.save``, as float64 arrays by name.

    Raises:
        NotTheFastPath: anything but a plain state dict of CPU tensors in the zip format.
    """
    try:
        archive = zipfile.ZipFile(io.BytesIO(raw))
    except zipfile.BadZipFile:
        raise NotTheFastPath("not the zip format") from None
    with archive:
        if sum(info.file_size for info in archive.infolist()) > len(raw):
            # torch stores its members uncompressed: more inflated bytes than the file holds is
            # not what torch writes (and is never inflated here)
            raise NotTheFastPath("compressed members")
        pickles = [n for n in archive.namelist() if n.endswith("/data.pkl") and n.count("/") == 1]
        if len(pickles) != 1:
            raise NotTheFastPath("no single data.pkl")
        prefix = pickles[0].split("/", 1)[0]
        names = set(archive.namelist())
        if f"{prefix}/byteorder" in names and archive.read(f"{prefix}/byteorder") != b"little":
            raise NotTheFastPath("big-endian storages")
        try:
            state = _Unpickler(archive.read(pickles[0]), archive, prefix).load()
        except NotTheFastPath:
            raise
        except Exception as exc:  # a malformed pickle: torch says what is wrong with it
            raise NotTheFastPath(exc.__class__.__name__) from None
    if not isinstance(state, dict):
        raise NotTheFastPath("not a dict")
    return {k: v for k, v in state.items() if isinstance(v, np.ndarray)}
