"""Reading the pickles that checkpoints carry, without running the code they name.

A pickle is a program: every ``GLOBAL`` names a callable that the loader imports and calls.
Checkpoint pickles (an SB3 ``vecnormalize.pkl``, the ``:serialized:`` class references in
an SB3 zip) only need data: numpy arrays and dtypes, dicts, and a handful of classes whose
fields we read. :class:`RestrictedUnpickler` admits exactly those: numpy's array and dtype
reconstruction, and, for an allowed class name, a :class:`Fields` stand-in that records
the object's state without importing or calling the class. Any other global is refused
with :class:`UnsafePickle` (a ``ControllerLoadError``, exit 2), before anything runs.
"""

from __future__ import annotations

import io
import pickle
from typing import Any

import numpy as np

from clearance.errors import ControllerLoadError

#: numpy's own reconstruction entry points (numpy 1.x and 2.x module names).
_NUMPY = {
    ("numpy.core.multiarray", "_reconstruct"), ("numpy._core.multiarray", "_reconstruct"),
    ("numpy", "ndarray"), ("numpy", "dtype"),
    ("numpy.core.multiarray", "scalar"), ("numpy._core.multiarray", "scalar"),
    ("numpy.core.numeric", "_frombuffer"), ("numpy._core.numeric", "_frombuffer"),
}


class UnsafePickle(ControllerLoadError):
    """A checkpoint pickle names code outside what such a file needs."""


class Fields:
    """A stand-in for an object of an allowed class: its name and the state it was pickled with."""

    def __init__(self, qualname: str, *args: Any) -> None:
        self.qualname = qualname
        self.args = args
        self.state: dict[str, Any] = {}

    def __setstate__(self, state: Any) -> None:
        if isinstance(state, tuple) and len(state) == 2 and all(isinstance(x, (dict, type(None))) for x in state):
            state = {**(state[0] or {}), **(state[1] or {})}  # the (dict, slots) form
        self.state = dict(state) if isinstance(state, dict) else {"value": state}

    def get(self, key: str, default: Any = None) -> Any:
        return self.state.get(key, default)


class _Generator:
    """numpy's Generator/BitGenerator pickle constructors: a space's sampling stream is not needed."""

    def __call__(self, *args: Any) -> Fields:
        return Fields("numpy.random.Generator")


#: What numpy pickles a Generator with (numpy 2: the bit generator's class and its SeedSequence
#: by name): stand-ins that build nothing — a space's or an env's sampling stream is not needed.
_NUMPY_RANDOM = frozenset({"__generator_ctor", "__bit_generator_ctor", "__randomstate_ctor",
                           "__pyx_unpickle_SeedSequence", "SeedSequence", "PCG64", "PCG64DXSM", "MT19937",
                           "Philox", "SFC64"})


class RestrictedUnpickler(pickle.Unpickler):
    """Unpickle data and the named classes only (``allowed``: ``"module.Class"`` strings)."""

    def __init__(self, data: bytes, allowed: frozenset[str], what: str) -> None:
        super().__init__(io.BytesIO(data))
        self._allowed = allowed
        self._what = what

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in _NUMPY:
            return _numpy_global(module, name)
        if module == "collections" and name == "OrderedDict":
            return dict
        if module.startswith("numpy.random") and name in _NUMPY_RANDOM:
            return _Generator()
        qualname = f"{module}.{name}"
        if qualname in self._allowed or _space_name(qualname) in self._allowed:
            return _class_stand_in(qualname)
        raise UnsafePickle(f"expected {self._what} holding only data, got a reference to {qualname} "
                           "(not read: a pickle runs the code it names; --trust-model-code hands it to SB3)")


#: The most an array in a checkpoint pickle may hold: statistics and spaces are a few hundred
#: numbers; a 153-byte pickle must not make a 2.4 GB array (a huge shape, or a stride-0 view that
#: a later copy materializes).
MAX_ARRAY_BYTES = 64 << 20


def _ndarray(shape: Any, dtype: Any = float, buffer: Any = None, offset: Any = 0, strides: Any = None,
             order: Any = None) -> np.ndarray:
    """``numpy.ndarray(...)`` as a pickle may call it, bounded: no strides, a modest size."""
    try:
        dims = (int(shape),) if isinstance(shape, int) else tuple(int(d) for d in shape)
        size = int(np.prod(dims, dtype=np.float64)) * np.dtype(dtype).itemsize
    except (TypeError, ValueError, OverflowError):
        raise ControllerLoadError("expected an array shape and dtype in a checkpoint pickle, got something else") from None
    if strides is not None or any(d < 0 for d in dims) or size > MAX_ARRAY_BYTES:
        raise UnsafePickle(f"expected arrays of at most {MAX_ARRAY_BYTES >> 20} MiB without strides in a checkpoint "
                           f"pickle, got shape {dims[:4]} of {size:,} bytes" + (" with strides" if strides else ""))
    return np.ndarray(dims, dtype, buffer, offset, None, order)


_RECONSTRUCT: Any = np.ndarray.__reduce__(np.zeros(0))[0]


def _reconstruct(cls: Any, *args: Any) -> np.ndarray:
    """numpy's ``_reconstruct(ndarray, (0,), b'b')``, the empty array a BUILD then fills (from
    data the pickle holds, so bounded by its size); ``ndarray`` here is our bounded stand-in."""
    return _RECONSTRUCT(np.ndarray if cls is _ndarray else cls, *args)


def _numpy_global(module: str, name: str) -> Any:
    if name == "ndarray":
        return _ndarray
    if name == "_reconstruct":
        return _reconstruct
    if name == "scalar":
        return np.float64(0).__reduce__()[0]
    if name == "_frombuffer":
        return _frombuffer
    return getattr(np, name)


def _frombuffer(buf: bytes, dtype: Any, shape: Any, order: Any) -> np.ndarray:
    return np.frombuffer(buf, dtype=dtype).reshape(shape, order=order).copy()


def _space_name(qualname: str) -> str:
    """gym-era and gymnasium space classes under one name (``spaces.box.Box``)."""
    for prefix in ("gymnasium.", "gym."):
        if qualname.startswith(prefix + "spaces."):
            return qualname[len(prefix):]
    return qualname


def _class_stand_in(qualname: str) -> type:
    """A class whose instances are :class:`Fields` (pickle's NEWOBJ instantiates the class itself)."""

    def new(cls: type, *args: Any) -> Fields:
        return Fields(qualname, *args)

    return type(qualname.rsplit(".", 1)[-1], (), {"__new__": new, "qualname": qualname})


def restricted_loads(data: bytes, allowed: frozenset[str], what: str) -> Any:
    """Unpickle ``data`` admitting only numpy data and the ``allowed`` classes; else UnsafePickle."""
    try:
        return RestrictedUnpickler(data, allowed, what).load()
    except UnsafePickle:
        raise
    except (pickle.UnpicklingError, EOFError, TypeError, ValueError, AttributeError, IndexError, KeyError,
            RecursionError, MemoryError, ImportError) as exc:
        raise ControllerLoadError(f"expected {what}, got an unreadable pickle ({exc.__class__.__name__}: "
                                  f"{str(exc)[:120]})") from None


class _Name:
    """A class reference read as its name only (``module.qualname``)."""

    def __init__(self, module: str, name: str) -> None:
        self.qualname = f"{module}.{name}"


class _NameUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        return _Name(module, name)


def class_name(data: bytes) -> str | None:
    """The ``module.Class`` a pickled class reference names, or None if it is anything else."""
    try:
        obj = _NameUnpickler(io.BytesIO(data)).load()
    except Exception:  # noqa: BLE001 - a pickle that calls anything is not a bare class reference
        return None
    return obj.qualname if isinstance(obj, _Name) else None
