"""Reading Stable-Baselines3 zips.

A SB3 zip carries cloudpickled objects in its ``data`` JSON; SB3's own loader unpickles
them, which runs whatever code they contain. By default clearance never does: it reads
the weights from ``policy.pth`` with ``torch.load(weights_only=True)`` and the
architecture from the zip's readable JSON fields and the tensor shapes. Only
``trust_model_code=True`` hands the file to SB3's loader.

Supported: PPO and A2C (Gaussian MLP, deterministic action = clipped mean), SAC (squashed
Gaussian, tanh of the mean) and TD3 (deterministic tanh actor), with MlpPolicy.
"""

from __future__ import annotations

import io
import json
import re
import warnings
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from clearance.errors import ControllerLoadError, expected
from clearance.policies.mlp import MLPPolicy

_ACTIVATION_NAMES = {"Tanh": "tanh", "ReLU": "relu", "ELU": "elu", "LeakyReLU": "leaky_relu"}


def _import_torch():
    try:
        import torch
    except ImportError:
        raise ControllerLoadError(expected("torch installed to read an SB3 zip (pip install 'clearance[train]')",
                                           "no torch")) from None
    return torch


def _parse_floats(text: object, n: int) -> np.ndarray:
    if isinstance(text, (int, float)):
        return np.full(n, float(text))
    if not isinstance(text, str):
        raise ControllerLoadError(expected("readable action-space bounds in the SB3 zip", text))
    values = [float(v) for v in re.findall(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?inf", text)]
    if len(values) == 1:
        values = values * n
    if len(values) != n:
        raise ControllerLoadError(expected(f"{n} action bounds", text))
    return np.asarray(values)


def _sequential_layers(state: dict[str, np.ndarray], prefix: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """Linear layers ``prefix.K.weight`` of an nn.Sequential, in order of K."""
    idx = sorted({int(m.group(1)) for k in state if (m := re.fullmatch(re.escape(prefix) + r"\.(\d+)\.weight", k))})
    return [(state[f"{prefix}.{i}.weight"], state[f"{prefix}.{i}.bias"]) for i in idx]


#: Inflated size limits of an SB3 zip's members (a zip bomb is refused before it is read).
MAX_DATA_BYTES = 64 << 20
MAX_WEIGHTS_BYTES = 1 << 30


def read_sb3_zip(path: str | Path, name: str | None = None) -> MLPPolicy:
    """A numpy MLPPolicy from a SB3 zip, without unpickling anything."""
    path = Path(path)
    try:
        zf = zipfile.ZipFile(path)
    except FileNotFoundError:
        raise ControllerLoadError(expected("an existing SB3 model file", str(path))) from None
    except (OSError, zipfile.BadZipFile) as exc:
        raise ControllerLoadError(expected("a SB3 model zip", f"{path} ({exc.__class__.__name__}: {exc})")) from None
    with zf:
        names = set(zf.namelist())
        if not {"data", "policy.pth"} <= names:
            raise ControllerLoadError(expected("a SB3 zip with data and policy.pth", f"{path} holding {sorted(names)[:4]}"))
        for member, limit in (("data", MAX_DATA_BYTES), ("policy.pth", MAX_WEIGHTS_BYTES)):
            size = zf.getinfo(member).file_size  # as declared; checked before anything is inflated
            if size > limit:
                raise ControllerLoadError(expected(f"a SB3 zip whose {member} inflates to ≤ {limit >> 20} MiB",
                                                   f"{size >> 20} MiB in {path}"))
        try:
            data = json.loads(zf.read("data"))
            raw = zf.read("policy.pth")
        except RecursionError:
            raise ControllerLoadError(expected("SB3 zip data nested a reasonable depth", f"{path}")) from None
        except (json.JSONDecodeError, UnicodeDecodeError, zipfile.BadZipFile, OSError, EOFError) as exc:
            raise ControllerLoadError(expected("a readable SB3 zip", f"{path} ({exc.__class__.__name__})")) from None
        version = zf.read("_stable_baselines3_version").decode(errors="replace") if "_stable_baselines3_version" in names else "?"
    torch = _import_torch()
    try:
        with warnings.catch_warnings():  # torch warns about pickle protocols; the error below says enough
            warnings.simplefilter("ignore")
            state_t = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for bad or unsafe pickles
        raise ControllerLoadError(expected("policy weights loadable with weights_only=True",
                                           f"{path} ({exc.__class__.__name__})")) from None
    if not isinstance(state_t, dict):
        raise ControllerLoadError(expected("a state dict in policy.pth", type(state_t).__name__))
    state = {k: v.detach().cpu().numpy() for k, v in state_t.items() if hasattr(v, "detach")}
    kwargs = data.get("policy_kwargs", {}) if isinstance(data, dict) else {}
    if isinstance(kwargs, dict) and kwargs.get("use_sde"):
        raise ControllerLoadError(expected("a policy without gSDE", "use_sde = true"))
    act_text = str(kwargs.get("activation_fn", "")) if isinstance(kwargs, dict) else ""
    activation = next((v for k, v in _ACTIVATION_NAMES.items() if re.search(rf"\.{k}'", act_text)), None)
    space = data.get("action_space", {})
    shape = space.get("_shape") if isinstance(space, dict) else None
    if not shape or len(shape) != 1:
        raise ControllerLoadError(expected("a 1-D Box action space in the SB3 zip", shape))
    n_act = int(shape[0])
    low, high = _parse_floats(space.get("low"), n_act), _parse_floats(space.get("high"), n_act)
    module = str((data.get("policy_class") or {}).get("__module__", ""))
    source: dict[str, Any] = {"sb3_zip": path.name, "sb3_version": version, "policy_module": module}

    if "action_net.weight" in state:  # PPO / A2C ActorCriticPolicy
        hidden = _sequential_layers(state, "mlp_extractor.policy_net")
        act = activation or "tanh"  # ActorCriticPolicy's default
        layers = [(w, b, act) for w, b in hidden] + [(state["action_net.weight"], state["action_net.bias"], "identity")]
        output, source["algorithm"] = "clip", "ppo/a2c"
    elif "actor.mu.weight" in state:  # SAC
        hidden = _sequential_layers(state, "actor.latent_pi")
        act = activation or "relu"
        layers = [(w, b, act) for w, b in hidden] + [(state["actor.mu.weight"], state["actor.mu.bias"], "identity")]
        output, source["algorithm"] = "tanh_scale", "sac"
    elif "actor.mu.0.weight" in state:  # TD3: Sequential ending in Tanh
        seq = _sequential_layers(state, "actor.mu")
        act = activation or "relu"
        layers = [(w, b, act) for w, b in seq[:-1]] + [(seq[-1][0], seq[-1][1], "identity")]
        output, source["algorithm"] = "tanh_scale", "td3"
    else:
        raise ControllerLoadError(expected("a PPO, A2C, SAC or TD3 MlpPolicy", f"weights {sorted(state)[:3]}"))
    return MLPPolicy(layers, output, low, high, name=name or path.stem, source=source)


class TrustedSB3Controller:
    """SB3's own loader and ``predict(deterministic=True)`` (runs the zip's pickled code)."""

    def __init__(self, path: str | Path) -> None:
        _import_torch()
        from stable_baselines3 import A2C, PPO, SAC, TD3

        with zipfile.ZipFile(path) as zf:
            module = str(json.loads(zf.read("data")).get("policy_class", {}).get("__module__", ""))
        algo = SAC if ".sac." in module else TD3 if ".td3." in module else PPO
        try:
            self.model = algo.load(str(path), device="cpu")
        except Exception:
            self.model = A2C.load(str(path), device="cpu")
        self.observation_dim = int(self.model.observation_space.shape[0])
        self.action_dim = int(self.model.action_space.shape[0])

    def act(self, observations: np.ndarray, generators=None) -> np.ndarray:
        actions, _ = self.model.predict(np.asarray(observations, dtype=np.float32), deterministic=True)
        return np.asarray(actions)
