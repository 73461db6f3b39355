"""The exported policy format: an MLP as plain arrays, evaluated in numpy.

``DIR/policy.npz`` holds the arrays (read with ``allow_pickle=False``: no code can hide
in it) and ``DIR/policy.json`` the architecture::

    {"format": "clearance-mlp", "version": 1, "name": "PPO-7M",
     "observation_dim": 8, "action_dim": 2,
     "layers": [{"weight": "w0", "bias": "b0", "activation": "tanh"}, ...],
     "output": "clip" | "tanh_scale", "action_low": [...], "action_high": [...],
     "source": {...}}

``output = "clip"`` is an on-policy Gaussian's deterministic action (PPO, A2C: the mean,
clipped to the action bounds, as SB3's ``predict`` does); ``"tanh_scale"`` a squashed
actor's (SAC, TD3: tanh, then scaled from [−1, 1] to the bounds); ``"argmax"`` a discrete
policy's (a Categorical head's logits or a DQN's Q-values: the index of the largest, the
first on a tie, as one number per row; ``action_low``/``action_high`` are 0 and n − 1).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from clearance.errors import ControllerLoadError, expected
from clearance.policies import arithmetic

FORMAT = "clearance-mlp"
#: Element-wise (so row-independent) activations, as torch.nn defines them (LeakyReLU's
#: default slope 0.01, GELU's exact erf form, Hardtanh's default ±1 unless a layer says
#: ``hardtanh:LIMIT`` — SAC's gSDE clips its mean with ±clip_mean). Transcendentals come from
#: ``policies/arithmetic.py`` (the same bits in every SIMD width); campaigns recorded under
#: the legacy arithmetic use numpy's own (``LEGACY_ACTIVATIONS``).
ACTIVATIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "tanh": arithmetic.tanh,
    "relu": lambda x: np.maximum(x, 0.0),
    "identity": lambda x: x,
    "elu": lambda x: np.where(x > 0, x, arithmetic.exp(np.minimum(x, 0.0)) - 1.0),
    "leaky_relu": lambda x: np.where(x > 0, x, 0.01 * x),
    "silu": lambda x: x * arithmetic.sigmoid(x),
    "gelu": lambda x: 0.5 * x * (1.0 + _erf(x / np.sqrt(2.0))),
}
LEGACY_ACTIVATIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    **ACTIVATIONS,
    "tanh": np.tanh,
    "elu": lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, 0.0))),
    "silu": lambda x: x / (1.0 + np.exp(-x)),
}


def _erf(x: np.ndarray) -> np.ndarray:
    from scipy.special import erf  # cephes' scalar code: no SIMD dispatch

    return erf(x)


def activation(name: object, forward: str = arithmetic.PORTABLE) -> Callable[[np.ndarray], np.ndarray]:
    """The function of an activation name (``hardtanh:2.0`` carries its limit) in ``forward``'s arithmetic."""
    table = LEGACY_ACTIVATIONS if forward == arithmetic.LEGACY else ACTIVATIONS
    if isinstance(name, str) and name.startswith("hardtanh:"):
        try:
            limit = float(name.partition(":")[2])
        except ValueError:
            limit = float("nan")
        if np.isfinite(limit) and limit > 0:
            return lambda x: np.clip(x, -limit, limit)
    if isinstance(name, str) and name in table:
        return table[name]
    raise ControllerLoadError(expected(f"an activation among {sorted(table)} or hardtanh:LIMIT", name))


class MLPPolicy:
    """A deterministic MLP controller in numpy whose every row is bitwise independent of its
    batch and of the machine.

    BLAS picks its matmul kernel (and so its summation order) by the CPU and the shape of the
    batch, and numpy's transcendentals by the SIMD level, so a plain forward pass gives a row
    different last bits in a batch of 16 than alone, or on another CPU — and the dynamics
    amplify them into different rollouts. The layers use ``policies/arithmetic.py``: exact
    slice products (the Ozaki scheme) and a tanh from IEEE basic operations, so rollout i's
    evidence is the same with 1 or 2 workers, batch size 1 or 16, on Ray, in replay/audit,
    and on an x86-64 host of any SIMD level. ``forward = "einsum-1"`` is the arithmetic of
    campaigns recorded before (float64 ``einsum``, numpy's tanh), for their audit.
    """

    def __init__(self, layers: list[tuple[np.ndarray, np.ndarray, str]], output: str,
                 action_low: np.ndarray, action_high: np.ndarray, name: str = "mlp",
                 source: dict[str, Any] | None = None, forward: str = arithmetic.PORTABLE) -> None:
        if not layers:
            raise ControllerLoadError(expected("an MLP with at least one layer", 0))
        for i, (w, b, act) in enumerate(layers):
            if w.ndim != 2 or b.shape != (w.shape[0],):
                raise ControllerLoadError(expected(f"layer {i} weight (out, in) and bias (out,)", (w.shape, b.shape)))
            if i and w.shape[1] != layers[i - 1][0].shape[0]:
                raise ControllerLoadError(expected(f"layer {i} input size {layers[i - 1][0].shape[0]}", w.shape[1]))
            activation(act)
        if output not in ("clip", "tanh_scale", "argmax"):
            raise ControllerLoadError(expected("output clip, tanh_scale or argmax", output))
        for i, (w, b, _) in enumerate(layers):
            for label, arr in (("weight", w), ("bias", b)):
                if not np.issubdtype(np.asarray(arr).dtype, np.floating) or not np.all(np.isfinite(arr)):
                    raise ControllerLoadError(expected(f"finite real numbers in layer {i} {label}",
                                                       str(np.asarray(arr).dtype)))
        self._raw = layers
        # Pre-transposed float64 weights (in, out), with their column slices.
        self._weights = [(arithmetic.Weights(w.T), b.astype(np.float64)) for w, b, _ in layers]
        self.output = output
        try:
            self.action_low = np.asarray(action_low, dtype=np.float64)
            self.action_high = np.asarray(action_high, dtype=np.float64)
        except (TypeError, ValueError):
            raise ControllerLoadError(expected("numbers for action_low and action_high", action_low)) from None
        self.observation_dim = layers[0][0].shape[1]
        self.action_dim = 1 if output == "argmax" else layers[-1][0].shape[0]
        if output == "argmax":
            from clearance.domains.base import ActionSpace

            self.action_space = ActionSpace("discrete", n=int(layers[-1][0].shape[0]))
        if self.action_low.shape != (self.action_dim,) or self.action_high.shape != (self.action_dim,):
            raise ControllerLoadError(expected(f"action bounds of length {self.action_dim}", self.action_low.shape))
        if not (np.all(np.isfinite(self.action_low)) and np.all(np.isfinite(self.action_high))
                and np.all(self.action_low <= self.action_high)):
            raise ControllerLoadError(expected("finite action bounds with action_low ≤ action_high",
                                               f"{self.action_low.tolist()} / {self.action_high.tolist()}"))
        self.name = name
        self.source = source or {}
        self.set_forward(forward)

    def set_forward(self, forward: str) -> None:
        """Compute in ``forward``'s arithmetic (``arithmetic.FORWARDS``)."""
        if forward not in arithmetic.FORWARDS:
            raise ControllerLoadError(expected(f"a forward pass among {list(arithmetic.FORWARDS)}", forward))
        self.forward = forward
        self._activations = [activation(a, forward) for _, _, a in self._raw]
        self._tanh = activation("tanh", forward)
        # A layer after a ReLU gets non-negative inputs (its row scale needs no abs).
        self._nonnegative = [False] + [a == "relu" for _, _, a in self._raw[:-1]]
        self._range = self.action_high - self.action_low

    def act(self, observations: np.ndarray, generators: Sequence[np.random.Generator] | None = None) -> np.ndarray:
        x = np.asarray(observations, dtype=np.float64)
        for k, ((weights, b), f, nonnegative) in enumerate(zip(self._weights, self._activations, self._nonnegative)):
            x = arithmetic.matmul(x, weights, self.forward, nonnegative, overwrite=k > 0)  # x is ours after layer 0
            x += b
            x = f(x)
        if self.output == "clip":
            return np.clip(x, self.action_low, self.action_high)
        if self.output == "argmax":  # comparisons only: exact in any arithmetic
            return np.argmax(x, axis=1).astype(np.float64)[:, None]
        if self.forward == arithmetic.LEGACY:  # as it was computed, to the bit
            return self.action_low + 0.5 * (np.tanh(x) + 1.0) * (self.action_high - self.action_low)
        # low + (tanh x + 1)·(high − low)/2 = low + (high − low)·σ(2x): one exp, fewer small calls.
        x *= -2.0
        x = arithmetic.exp(x)
        x += 1.0
        np.divide(self._range, x, out=x)
        x += self.action_low
        return x

    # -- the exported format ---------------------------------------------------------
    def save(self, directory: str | Path) -> list[Path]:
        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        arrays, layers = {}, []
        for i, (w, b, act) in enumerate(self._raw):
            arrays[f"w{i}"], arrays[f"b{i}"] = np.asarray(w, np.float32), np.asarray(b, np.float32)
            layers.append({"weight": f"w{i}", "bias": f"b{i}", "activation": act})
        meta = {
            "format": FORMAT, "version": 1, "name": self.name,
            "observation_dim": int(self.observation_dim), "action_dim": int(self.action_dim),
            "layers": layers, "output": self.output,
            "action_low": self.action_low.tolist(), "action_high": self.action_high.tolist(),
            "source": self.source,
        }
        npz, js = out / "policy.npz", out / "policy.json"
        np.savez(npz, **arrays)  # type: ignore[arg-type]  # numpy's stub reads **arrays as its keywords
        js.write_text(json.dumps(meta, indent=2) + "\n")
        return [js, npz]


def exported_files(directory: str | Path) -> list[Path]:
    d = Path(directory)
    return [d / "policy.json", d / "policy.npz"]


def load_exported(directory: str | Path) -> MLPPolicy:
    js, npz = exported_files(directory)
    try:
        meta = json.loads(js.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise ControllerLoadError(expected("a readable policy.json", f"{js} ({exc.__class__.__name__})")) from None
    except json.JSONDecodeError as exc:
        raise ControllerLoadError(expected("valid JSON in policy.json", f"{js}: {exc.msg}")) from None
    except RecursionError:
        raise ControllerLoadError(expected("policy.json nested a reasonable depth", str(js))) from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ControllerLoadError(expected(f"policy.json of format {FORMAT!r}", meta.get("format") if isinstance(meta, dict) else meta))
    try:
        with np.load(npz, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, EOFError) as exc:
        raise ControllerLoadError(expected("a readable policy.npz without pickled objects", f"{npz} ({exc})")) from None
    try:
        layers = [(arrays[l["weight"]], arrays[l["bias"]], l["activation"]) for l in meta["layers"]]
        return MLPPolicy(layers, meta["output"], np.asarray(meta["action_low"]), np.asarray(meta["action_high"]),
                         name=str(meta.get("name", Path(directory).name)), source=meta.get("source", {}))
    except (KeyError, TypeError) as exc:
        raise ControllerLoadError(expected("policy.json layers naming arrays in policy.npz", f"missing {exc}")) from None
