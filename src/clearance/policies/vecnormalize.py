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
    """What ``VecNormalize.normalize_obs`` uses at evaluation time. Of Dict observations,
    flattened in the policy's layout; ``normalized`` marks the components of the keys in
    ``norm_obs_keys`` (the others reach the policy as they are). None: every component."""

    mean: np.ndarray
    var: np.ndarray
    epsilon: float
    clip_obs: float
    norm_obs: bool
    normalized: np.ndarray | None = None


def _field(obj: Any, key: str) -> Any:
    """A field of the statistics as restricted unpickling gives them (a ``state`` mapping) or of
    the real object. Read from the instance's own dict, never through attribute lookup: an
    unpickled ``VecNormalize`` has no ``venv``, and its ``__getattr__`` recurses forever looking
    for any name it lacks."""
    if isinstance(obj, dict):
        return obj.get(key)
    own = getattr(obj, "__dict__", None)
    own = own if isinstance(own, dict) else {}
    state = own.get("state")
    if isinstance(state, dict):
        return state.get(key)
    return own.get(key)


def statistics_of(obj: Any, where: str, layout: tuple[tuple[str, int], ...] | None = None) -> ObservationStatistics:
    """The observation statistics of a ``VecNormalize`` (an object, or its unpickled state);
    of Dict observations (``layout``: the policy's keys and sizes), per key."""
    rms = _field(obj, "obs_rms")
    if isinstance(rms, dict):
        return _dict_statistics(obj, rms, where, layout)
    if layout is not None:
        raise ControllerLoadError(expected("per-key statistics for a policy on Dict observations",
                                           f"statistics of one vector in {where}"))
    mean, var = _field(rms, "mean"), _field(rms, "var")
    norm_obs = _field(obj, "norm_obs")
    epsilon, clip_obs = _field(obj, "epsilon"), _field(obj, "clip_obs")
    if _field(obj, "norm_obs_keys"):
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


def _dict_statistics(obj: Any, rms: dict[str, Any], where: str,
                     layout: tuple[tuple[str, int], ...] | None) -> ObservationStatistics:
    """SB3 keeps one ``RunningMeanStd`` per key of ``norm_obs_keys`` and normalizes those keys
    alone: flattened in the policy's layout, with the other keys' components left as they are."""
    if layout is None:
        raise ControllerLoadError(expected("statistics of vector observations",
                                           f"per-key (dict) statistics in {where} for a policy on vectors"))
    keys = _field(obj, "norm_obs_keys")
    keys = list(rms) if keys is None else keys
    if not isinstance(keys, (list, tuple)) or not all(isinstance(k, str) and k in rms for k in keys):
        raise ControllerLoadError(expected("norm_obs_keys naming keys of obs_rms", f"{str(keys)[:80]} in {where}"))
    sizes = dict(layout)
    unknown = [k for k in keys if k not in sizes]
    if unknown:
        raise ControllerLoadError(expected(f"statistics of the policy's keys {sorted(sizes)}", f"{unknown[0]!r} in {where}"))
    per_key = {key: statistics_of({"obs_rms": rms[key], "epsilon": _field(obj, "epsilon"),
                                   "clip_obs": _field(obj, "clip_obs"), "norm_obs": _field(obj, "norm_obs")},
                                  f"{where}[{key!r}]") for key in keys}
    means, variances, marks = [], [], []
    for key, size in layout:
        one = per_key.get(key)
        if one is not None and one.mean.shape != (size,):
            raise ControllerLoadError(expected(f"statistics of {size} components under {key!r}",
                                               f"{one.mean.shape[0]} in {where}"))
        means.append(one.mean if one else np.zeros(size))
        variances.append(one.var if one else np.ones(size))
        marks.append(np.full(size, one is not None))
    if not per_key:  # nothing normalized: the policy reads the observations as they are
        return ObservationStatistics(np.zeros(0), np.zeros(0), 0.0, 1.0, False)
    first = next(iter(per_key.values()))
    return ObservationStatistics(np.concatenate(means), np.concatenate(variances), first.epsilon, first.clip_obs,
                                 first.norm_obs, np.concatenate(marks))


def read_statistics(path: str | Path, *, trust_model_code: bool = False,
                    layout: tuple[tuple[str, int], ...] | None = None) -> ObservationStatistics:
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
    return statistics_of(obj, str(path), layout)
