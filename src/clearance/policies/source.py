"""The ``--controller`` grammar, parsed once: what a source names (a built-in, an SB3 zip, an RL
Zoo run folder, an ONNX model, an exported numpy policy, a ``module:callable``), where its file
is, and whether loading it runs code the gate did not write. The loader, the probe's caller,
the action-space lookup and the run-folder inference all read this parse, never the text.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from clearance.errors import ControllerLoadError, expected

#: What a controller source names (``zoo_run`` loads as an SB3 checkpoint: its recorded kind is ``sb3``).
SourceKind = Literal["builtin", "sb3", "zoo_run", "onnx", "exported", "module"]


@dataclass(frozen=True)
class ControllerSource:
    """One ``--controller`` value, parsed (:meth:`parse`)."""

    text: str
    kind: SourceKind
    #: The file or folder it names (None: a built-in or a ``module:callable``).
    path: Path | None = None

    @staticmethod
    def parse(text: str, builtins: Collection[str] = ()) -> ControllerSource:
        """What ``text`` names; ``builtins``: the domain's built-in controller names (a name among
        them is that built-in, whatever else it could read as).

        Raises:
            ControllerLoadError: ``text`` is empty or names nothing clearance reads.
        """
        if not isinstance(text, str) or not text:
            raise ControllerLoadError(expected("a controller specification", text))
        if text in builtins:
            return ControllerSource(text, "builtin")
        for prefix, kind in (("sb3:", "sb3"), ("onnx:", "onnx")):  # a prefix says it, whatever the file's suffix
            if text.startswith(prefix):
                return ControllerSource(text, kind, Path(text[len(prefix):]))  # type: ignore[arg-type]
        if text.endswith(".zip"):
            return ControllerSource(text, "sb3", Path(text))
        if text.endswith(".onnx"):
            return ControllerSource(text, "onnx", Path(text))
        path = Path(text)
        if path.is_dir():
            from clearance.policies.checkpoint import is_zoo_run

            exported = (path / "policy.json").exists() or not is_zoo_run(path)
            return ControllerSource(text, "exported" if exported else "zoo_run", path)
        if ":" in text and not path.exists():
            return ControllerSource(text, "module")
        raise ControllerLoadError(expected(
            f"a built-in controller{f' among {sorted(builtins)}' if builtins else ''}, an exported policy directory, "
            "an RL Zoo run folder, sb3:PATH.zip, onnx:PATH.onnx or module:callable", text))

    def runs_user_code(self, trust_model_code: bool) -> bool:
        """Whether loading it executes code the gate did not write: a ``module:callable`` import,
        an SB3 checkpoint unpickled by SB3 itself (``--trust-model-code``), or an ONNX model
        (onnxruntime parses and runs the graph: a native library on an untrusted file)."""
        if self.kind in ("onnx", "module"):
            return True
        return trust_model_code and self.kind in ("sb3", "zoo_run")

    @property
    def zip(self) -> Path | None:
        """The SB3 zip it names directly (``sb3:PATH`` or ``PATH.zip``)."""
        return self.path if self.kind == "sb3" else None


def runs_user_code(source: str, trust_model_code: bool) -> bool:
    """Whether loading ``source`` runs code the gate did not write (:meth:`ControllerSource.runs_user_code`);
    a source that names nothing runs nothing."""
    try:
        return ControllerSource.parse(source).runs_user_code(trust_model_code)
    except ControllerLoadError:
        return False
