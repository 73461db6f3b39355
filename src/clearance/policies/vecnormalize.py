"""SB3 ``vecnormalize.pkl``: the observation statistics a policy was trained behind.

The file is a pickle of the whole ``VecNormalize`` object. By default it is read with
:mod:`clearance.policies.safe_pickle`, admitting only what such a file holds (numpy
arrays, the ``VecNormalize`` and ``RunningMeanStd`` fields, the spaces by name); anything
else is refused, exit 2. With ``--trust-model-code`` Python's own unpickler reads it (as
SB3's ``VecNormalize.load`` does).
"""

from __future__ import annotations

import pickle
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from clearance.errors import ControllerLoadError, expected
from clearance.policies.safe_pickle import restricted_loads

ALLOWED = frozenset({
    "stable_baselines3.common.vec_env.vec_normalize.VecNormalize",
    "stable_baselines3.common.running_mean_std.RunningMeanStd",
    "spaces.box.Box", "spaces.dict.Dict", "spaces.discrete.Discrete",
})
#: A statistics file larger than this is not one (an 8-D file is ~2 KB).
MAX_BYTES = 16 << 20


@dataclass(frozen=True)
class ObservationStatistics:
    """What ``VecNormalize.normalize_obs`` uses at evaluation time."""

    mean: np.ndarray
    var: np.ndarray
    epsilon: float
    clip_obs: float
    norm_obs: bool


def _field(obj: Any, key: str) -> Any:
    if isinstance(obj, dict):
        return obj.get(key)
    state = getattr(obj, "state", None)
    if isinstance(state, dict):
        return state.get(key)
    return getattr(obj, key, None)


def statistics_of(obj: Any, where: str) -> ObservationStatistics:
    """The observation statistics of a ``VecNormalize`` (an object, or its unpickled state)."""
    rms = _field(obj, "obs_rms")
    mean, var = _field(rms, "mean"), _field(rms, "var")
    norm_obs = _field(obj, "norm_obs")
    epsilon, clip_obs = _field(obj, "epsilon"), _field(obj, "clip_obs")
    if isinstance(mean, dict) or _field(obj, "norm_obs_keys"):
        raise ControllerLoadError(expected("statistics of vector observations", f"per-key (dict) statistics in {where}"))
    try:
        mean = np.asarray(mean, dtype=np.float64)
        var = np.asarray(var, dtype=np.float64)
        epsilon, clip_obs = float(epsilon), float(clip_obs)
    except (TypeError, ValueError):
        raise ControllerLoadError(expected(f"SB3 observation statistics in {where} (obs_rms.mean, obs_rms.var, "
                                           "epsilon, clip_obs)",
                                           f"fields {sorted(getattr(obj, 'state', {}) or {})[:6]}")) from None
    if mean.ndim != 1 or var.shape != mean.shape or not (np.all(np.isfinite(mean)) and np.all(np.isfinite(var))):
        raise ControllerLoadError(expected("finite 1-D obs_rms.mean and obs_rms.var of one size",
                                           f"{mean.shape} / {var.shape} in {where}"))
    if np.any(var < 0) or not epsilon >= 0 or not clip_obs > 0:
        raise ControllerLoadError(expected("var ≥ 0, epsilon ≥ 0 and clip_obs > 0", where))
    if norm_obs is not None and not isinstance(norm_obs, (bool, np.bool_)):
        raise ControllerLoadError(expected(f"norm_obs to be true or false in {where}", type(norm_obs).__name__))
    return ObservationStatistics(mean, var, epsilon, clip_obs, bool(norm_obs) if norm_obs is not None else True)


def read_statistics(path: str | Path, *, trust_model_code: bool = False) -> ObservationStatistics:
    """The observation statistics in ``path``; ControllerLoadError if they cannot be used."""
    path = Path(path)
    try:
        if path.stat().st_size > MAX_BYTES:
            raise ControllerLoadError(expected(f"a vecnormalize.pkl of ≤ {MAX_BYTES >> 20} MiB", str(path)))
        data = path.read_bytes()
    except OSError as exc:
        raise ControllerLoadError(expected("a readable vecnormalize.pkl", f"{path} ({exc.__class__.__name__})")) from None
    what = f"SB3 observation statistics in {path.name}"
    if trust_model_code:
        try:
            obj = pickle.loads(data)  # noqa: S301 - the user asked for it (--trust-model-code)
        except Exception as exc:  # noqa: BLE001 - a pickle raises anything
            raise ControllerLoadError(expected(what, f"{exc.__class__.__name__}: {str(exc)[:160]}")) from None
    else:
        obj = restricted_loads(data, ALLOWED, what)
    return statistics_of(obj, str(path))
