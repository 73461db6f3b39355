"""The files a recorded controller was read from, found again without loading it (no user code
runs): what a signed verdict names as its subject.

A campaign records a controller's identity (one SHA-256 over the files it reads, names and
contents, ``base.sha256_files``) and its source. For a controller read from files (an SB3 zip
with the statistics and RL Zoo settings beside it, a run folder, an exported policy, an ONNX
model with its external data) the files are found the way the loader finds them, and their
identity recomputed: equal to the recorded one, they are the files that were validated.
Built-in and ``module:callable`` controllers have no file set to check here (their identity
includes source code): ``None``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from clearance.errors import ControllerLoadError, expected
from clearance.policies import checkpoint
from clearance.policies.base import sha256_file, sha256_files
from clearance.policies.mlp import exported_files
from clearance.policies.source import ControllerSource

__all__ = ["recorded_files"]


def _files(source: str, kind: str, options: Mapping[str, Any]) -> list[Path] | None:
    parsed = ControllerSource.parse(source) if kind in ("sb3", "onnx") else None
    if kind == "sb3":
        zip_path = parsed.zip if parsed is not None else None
        if zip_path is not None:
            vec = options.get("vecnormalize")
            return checkpoint.from_zip(zip_path, Path(vec) if vec else None).files
        return checkpoint.from_run_folder(Path(source)).files
    if kind == "exported":
        return exported_files(source)
    if kind == "onnx":
        from clearance.policies.onnx_files import onnx_files

        path = parsed.path if parsed is not None and parsed.kind == "onnx" else None
        return onnx_files(path) if path is not None else None
    return None


def recorded_files(controller: Mapping[str, Any]) -> list[Path] | None:
    """The files of a recorded controller (``campaign.controller``), checked against its
    recorded identity; ``None`` for a controller that is not a set of files.

    Raises:
        ControllerLoadError: the files are missing, or are not the files the campaign read.
    """
    source, kind = str(controller.get("spec", "")), str(controller.get("kind", ""))
    try:
        files = _files(source, kind, controller)
    except OSError as exc:
        raise ControllerLoadError(expected(f"the files of controller {source}", f"{exc.__class__.__name__}")) from None
    if files is None:
        return None
    missing = [str(f) for f in files if not Path(f).is_file()]
    if missing:
        raise ControllerLoadError(expected(f"the files of controller {source}", f"{missing[0]} missing"))
    digest = sha256_file(files[0]) if kind == "onnx" and len(files) == 1 else sha256_files(files)
    if digest != controller.get("sha256"):
        raise ControllerLoadError(expected(f"the files the campaign validated (identity {str(controller.get('sha256'))[:12]}…)",
                                           f"{source} with identity {digest[:12]}… (changed since)"))
    return [Path(f) for f in files]
