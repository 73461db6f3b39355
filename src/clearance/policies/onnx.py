"""ONNX controllers (``onnx:FILE``): the artifact a team deploys is the artifact validated.

The model takes a batch of float32 observations (its first input) and gives actions (its
first output), as ``torch.onnx.export`` of a policy's deterministic forward does. It runs
in onnxruntime (``pip install 'clearance[onnx]'``) with one thread, one row per call:
an optimized kernel may sum a row differently in a batch of 16 than alone, and a
rollout's evidence must not depend on its batch-mates.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from clearance._imports import optional_import
from clearance.errors import ControllerLoadError, expected

MAX_BYTES = 256 << 20


class OnnxController:
    def __init__(self, path: str | Path, domain: Any = None) -> None:
        path = Path(path)
        ort = optional_import("onnxruntime", "an ONNX controller", "onnx", ControllerLoadError)
        if path.stat().st_size > MAX_BYTES:
            raise ControllerLoadError(expected(f"an ONNX model of ≤ {MAX_BYTES >> 20} MiB", str(path)))
        options = ort.SessionOptions()
        options.intra_op_num_threads = 1
        options.inter_op_num_threads = 1
        options.log_severity_level = 3
        try:
            self._session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        except Exception as exc:  # noqa: BLE001 - onnxruntime raises its own types for bad files
            raise ControllerLoadError(expected("an ONNX model onnxruntime can load",
                                               f"{path.name} ({exc.__class__.__name__}: {str(exc)[:160]})")) from None
        inputs, outputs = self._session.get_inputs(), self._session.get_outputs()
        if len(inputs) != 1:
            raise ControllerLoadError(expected("an ONNX model with one input (the observations)",
                                               f"{len(inputs)} inputs in {path.name}"))
        self._input, self._output = inputs[0].name, outputs[0].name
        self.observation_dim = _last_dim(inputs[0].shape)
        self.action_dim = _last_dim(outputs[0].shape)

    def act(self, observations: np.ndarray, generators: Any = None) -> np.ndarray:
        obs = np.asarray(observations, dtype=np.float32)
        rows = [self._session.run([self._output], {self._input: obs[b:b + 1]})[0] for b in range(len(obs))]
        return np.concatenate(rows, axis=0).astype(np.float64) if rows else np.zeros((0, self.action_dim or 0))


def _last_dim(shape: Any) -> int | None:
    if isinstance(shape, (list, tuple)) and len(shape) == 2 and isinstance(shape[1], int):
        return shape[1]
    return None
