"""A controller given as a Python object (the API's in-memory formats), with its identity."""

from __future__ import annotations

import inspect
import tempfile
from pathlib import Path
from typing import Any

from clearance.domains import Domain
from clearance.errors import ControllerLoadError, expected
from clearance.policies.base import LoadedController, sha256_text
from clearance.policies.formats import as_controller


def controller_from_object(obj: Any, domain: Domain, vecnormalize: Any = None) -> LoadedController:
    """A controller given as a Python object, with an identity computed from what it is.

    An SB3 model (``.policy`` and ``.save``) is exported to our numpy format on the fly and
    hashed from its weights: its evidence is then bitwise the same as from its zip. A model
    trained behind ``VecNormalize`` is validated behind its statistics, as its folder would be:
    ``vecnormalize`` (a ``VecNormalize``, or the path of its ``vecnormalize.pkl``), else the
    model's own ``get_vec_normalize_env()`` — never on raw observations. A
    Controller, an object with ``predict``, or a function is used as it is, identified by
    its class's source code (declare ``clearance_identity`` to cover the files it reads).
    """
    if hasattr(obj, "policy") and callable(getattr(obj, "save", None)) and hasattr(obj, "observation_space"):
        from clearance.policies.sb3 import read_sb3_zip

        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "model.zip"
            obj.save(path)
            policy = read_sb3_zip(path, name=type(obj).__name__)
        digest = policy_digest(policy)
        stats = _statistics(obj, vecnormalize)
        if stats is not None and stats.norm_obs:
            from clearance.policies.wrappers import NormalizeObservations

            policy = NormalizeObservations(policy, stats.mean, stats.var, stats.epsilon, stats.clip_obs)
            digest = sha256_text(digest + stats.mean.tobytes().hex() + stats.var.tobytes().hex()
                                 + repr((stats.epsilon, stats.clip_obs)))
        return LoadedController(policy, type(obj).__name__, digest, f"<{type(obj).__name__} in memory>", "sb3-memory",
                                {} if stats is None else {"vecnormalize": "in memory"})
    if vecnormalize is not None:
        raise ControllerLoadError(expected("vecnormalize= only with an SB3 model", type(obj).__name__))
    controller = as_controller(obj, functions=True)
    if controller is None:
        raise ControllerLoadError(expected("a Controller, an object with predict(obs, deterministic=True), a function "
                                           "or a controller specification", type(obj).__name__))
    source_of = obj if inspect.isfunction(obj) else type(obj)
    try:
        source = inspect.getsource(source_of)
    except (OSError, TypeError):
        source = repr(source_of)
    name = getattr(obj, "name", None) or getattr(source_of, "__name__", type(obj).__name__)
    options = {"identity": "declared"} if getattr(obj, "clearance_identity", None) is not None else {}
    digest = sha256_text(source + str(getattr(obj, "clearance_identity", "")))
    return LoadedController(controller, str(name), digest, f"<{source_of.__qualname__} in memory>", "object", options)


def _statistics(model: Any, vecnormalize: Any) -> Any:
    """The observation statistics an in-memory SB3 model was trained behind, or None."""
    from clearance.policies.vecnormalize import read_statistics, statistics_of

    if isinstance(vecnormalize, (str, Path)):
        return read_statistics(vecnormalize)
    source = vecnormalize if vecnormalize is not None else getattr(model, "get_vec_normalize_env", lambda: None)()
    return None if source is None else statistics_of(source, f"the {type(source).__name__} of the model")


def policy_digest(policy: Any) -> str:
    """SHA-256 of an MLP's arrays and output mapping: the identity of weights, wherever they came from."""
    import hashlib

    import numpy as np

    h = hashlib.sha256()
    for w, b, act in policy._raw:
        h.update(np.ascontiguousarray(w, np.float32).tobytes() + np.ascontiguousarray(b, np.float32).tobytes())
        h.update(act.encode())
    h.update(policy.output.encode() + policy.action_low.tobytes() + policy.action_high.tobytes())
    return h.hexdigest()
