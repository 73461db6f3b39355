"""The files an ONNX model is made of: the ``.onnx`` and its external-data files.

A model saved with external data (``onnx.save(..., save_as_external_data=True)``, or any
model over protobuf's 2 GiB) keeps its weights in files beside it, named by the
``external_data`` entry ``location`` of each tensor whose ``data_location`` is EXTERNAL.
They are part of the controller: a changed ``w.bin`` is another controller, so the
identity covers them. The ``onnx`` package is not a dependency; this reads the protobuf
wire format directly, following only the messages that can hold tensors (ONNX's
``onnx.proto``: ModelProto.graph = 7 and functions = 25, GraphProto.node = 1,
initializer = 5, sparse_initializer = 15, NodeProto.attribute = 5, AttributeProto.t = 5,
g = 6, tensors = 10, graphs = 11, FunctionProto.node = 7, SparseTensorProto.values = 1
and indices = 2, TensorProto.external_data = 13 and data_location = 14).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from clearance.errors import ControllerLoadError, expected

_EXTERNAL = 1
#: Which fields of which message hold which message: (message, field) → message.
_CHILDREN = {
    ("model", 7): "graph", ("model", 25): "function",
    ("graph", 1): "node", ("graph", 5): "tensor", ("graph", 15): "sparse",
    ("function", 7): "node",
    ("node", 5): "attribute",
    ("attribute", 5): "tensor", ("attribute", 6): "graph", ("attribute", 10): "tensor", ("attribute", 11): "graph",
    ("sparse", 1): "tensor", ("sparse", 2): "tensor",
}


def _varint(data: bytes, pos: int) -> tuple[int, int]:
    value, shift = 0, 0
    while True:
        if pos >= len(data) or shift > 63:
            raise ValueError("truncated varint")
        byte = data[pos]
        value |= (byte & 0x7F) << shift
        pos, shift = pos + 1, shift + 7
        if byte < 0x80:
            return value, pos


def _fields(data: bytes) -> Iterator[tuple[int, int, int | bytes]]:
    """(field number, wire type, value) of one protobuf message."""
    pos = 0
    while pos < len(data):
        key, pos = _varint(data, pos)
        field, wire = key >> 3, key & 7
        if wire == 0:
            value, pos = _varint(data, pos)
            yield field, wire, value
        elif wire == 2:
            size, pos = _varint(data, pos)
            if pos + size > len(data):
                raise ValueError("truncated field")
            yield field, wire, data[pos:pos + size]
            pos += size
        elif wire in (1, 5):
            pos += 8 if wire == 1 else 4
        else:
            raise ValueError(f"wire type {wire}")


def _locations(data: bytes, kind: str, depth: int = 0) -> Iterator[str]:
    if depth > 64:
        raise ValueError("nested too deep")
    if kind == "tensor":
        external, location = False, None
        for field, _, value in _fields(data):
            if field == 14 and value == _EXTERNAL:
                external = True
            elif field == 13 and isinstance(value, bytes):
                entry = {f: v for f, _, v in _fields(value) if isinstance(v, bytes)}
                if entry.get(1) == b"location":
                    location = entry.get(2, b"").decode("utf-8", "replace")
        if external and location:
            yield location
        return
    for field, wire, value in _fields(data):
        child = _CHILDREN.get((kind, field))
        if child is not None and wire == 2 and isinstance(value, bytes):
            yield from _locations(value, child, depth + 1)


def onnx_files(path: Path) -> list[Path]:
    """``path`` and the external-data files its tensors name (each once, sorted), checked to exist
    inside the model's folder."""
    try:
        locations = sorted(set(_locations(path.read_bytes(), "model")))
    except ValueError as exc:
        raise ControllerLoadError(expected("an ONNX model file (protobuf)", f"{path.name} ({exc})")) from None
    files = [path]
    base = path.parent.resolve()
    for location in locations:
        target = (base / location).resolve()
        if Path(location).is_absolute() or base not in target.parents:
            raise ControllerLoadError(expected("external data inside the ONNX model's folder", location))
        if not target.is_file():
            raise ControllerLoadError(expected(f"the external-data file {location} of {path.name}", "no such file"))
        files.append(target)
    return files
