"""Reading Stable-Baselines3 zips.

A SB3 zip carries cloudpickled objects in its ``data`` JSON; SB3's own loader unpickles
them, which runs whatever code they contain. By default clearance never does: it reads
the weights from ``policy.pth`` (``torch_archive``: torch's zip format read without torch, any
other content left to ``torch.load(weights_only=True)``), the architecture
from the tensor names and shapes, and the rest from the zip's readable JSON fields (class
references are read as names only, ``safe_pickle.class_name``). Only
``trust_model_code=True`` hands the file to SB3's loader.

Read (SB3 1.x and 2.x layouts, gym and gymnasium space names), each checked against SB3's
``predict(deterministic=True)`` by a round-trip test:

- PPO, A2C, TRPO (``ActorCriticPolicy``; shared layers of SB3 1.x; gSDE, ``squash_output``):
  the mean action, clipped to the bounds (tanh and rescaled when squashed);
- SAC, TQC (squashed Gaussian; gSDE's ``Hardtanh(clip_mean)``): tanh of the mean, rescaled;
- TD3, DDPG (deterministic tanh actor), ARS (linear or MLP, with or without bias,
  ``squash_output``; sb3-contrib 1.x's ``nn.Linear`` layout too; Box or Discrete actions);
- RecurrentPPO (``MlpLstmPolicy``): an LSTM whose state follows the rollout;
- ``Discrete(n)`` actions: PPO, A2C, TRPO (a Categorical head), DQN and QR-DQN — the argmax
  of the logits, the Q-values or the quantiles' mean;
- activations ReLU, Tanh, ELU, LeakyReLU, SiLU, GELU from ``policy_kwargs``.

Refused with a message naming what is not supported (never guessed): MultiDiscrete,
MultiBinary or Dict actions, image or dict observations, custom feature extractors,
unknown activations, weights that match no family above.
"""

from __future__ import annotations

import base64
import io
import json
import re
import warnings
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from clearance._imports import optional_import
from clearance.errors import ControllerLoadError, expected
from clearance.policies.mlp import MLPPolicy
from clearance.policies.safe_pickle import class_name
from clearance.policies.torch_archive import NotTheFastPath, read_state_dict

#: torch.nn class names → our activation names.
ACTIVATION_NAMES = {"Tanh": "tanh", "ReLU": "relu", "ELU": "elu", "LeakyReLU": "leaky_relu", "SiLU": "silu",
                    "GELU": "gelu"}


def _import_torch() -> Any:
    return optional_import("torch", "reading an SB3 zip", "train", ControllerLoadError)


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
    """Linear layers ``prefix.K.weight`` of an nn.Sequential, in order of K (a layer without
    bias, as ARS's linear policy, gets zeros)."""
    idx = sorted({int(m.group(1)) for k in state if (m := re.fullmatch(re.escape(prefix) + r"\.(\d+)\.weight", k))})
    return [(state[f"{prefix}.{i}.weight"], state.get(f"{prefix}.{i}.bias", np.zeros(state[f"{prefix}.{i}.weight"].shape[0])))
            for i in idx]


#: Inflated size limits of an SB3 zip's members (a zip bomb is refused before it is read).
MAX_DATA_BYTES = 64 << 20
MAX_WEIGHTS_BYTES = 1 << 30


@dataclass
class SB3Zip:
    """What a SB3 zip says, read without unpickling: its JSON fields and its weights."""

    path: Path
    data: dict[str, Any]
    state: dict[str, np.ndarray]
    version: str

    @property
    def policy_kwargs(self) -> dict[str, Any]:
        kwargs = self.data.get("policy_kwargs")
        return kwargs if isinstance(kwargs, dict) else {}

    @property
    def policy_class(self) -> str:
        """``module.Class`` of the policy, from the pickled class reference read as a name."""
        field = self.data.get("policy_class")
        if not isinstance(field, dict):
            return ""
        try:
            name = class_name(base64.b64decode(str(field.get(":serialized:", "")), validate=False))
        except (ValueError, TypeError):
            name = None
        return name or str(field.get("__module__", ""))

    def space(self, key: str) -> tuple[str, list[int] | None, dict[str, Any]]:
        """(class name, shape, fields) of ``observation_space`` or ``action_space``: SB3 2.x
        writes ``_shape``, 1.x ``shape`` (as a list or as text); gym or gymnasium classes."""
        space = self.data.get(key)
        if not isinstance(space, dict):
            raise ControllerLoadError(expected(f"an {key} in the SB3 zip", type(space).__name__))
        kind = re.sub(r"^<class '(?:gymnasium|gym)\.spaces\.[a-z_]+\.(\w+)'>$", r"\1", str(space.get(":type:", "")))
        shape = space.get("_shape", space.get("shape"))
        if isinstance(shape, str):
            shape = [int(v) for v in re.findall(r"\d+", shape)]
        if not (isinstance(shape, list) and all(isinstance(v, int) for v in shape)):
            shape = None
        return kind, shape, space


def open_sb3_zip(path: str | Path) -> SB3Zip:
    """The JSON fields and weights of a SB3 zip (bounded sizes; the weights as ``torch_archive`` or a
    ``weights_only`` torch load reads them)."""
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
    if not isinstance(data, dict):
        raise ControllerLoadError(expected("a JSON object in the SB3 zip's data", type(data).__name__))
    try:
        state = read_state_dict(raw)  # torch's archive format read without torch: the common case
    except NotTheFastPath:
        state = _torch_state_dict(raw, path)  # anything else: torch decides, as it always did
    return SB3Zip(path, data, state, version.strip())


def _torch_state_dict(raw: bytes, path: Path) -> dict[str, np.ndarray]:
    """``policy.pth`` loaded by ``torch.load(weights_only=True)``: float64 arrays by name."""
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
    return {k: v.detach().cpu().double().numpy() for k, v in state_t.items() if hasattr(v, "detach")}


def _activation(z: SB3Zip, default: str) -> str:
    text = z.policy_kwargs.get("activation_fn")
    if text is None:
        return default
    m = re.search(r"\.(\w+)'>$", str(text))
    if not m or m.group(1) not in ACTIVATION_NAMES:
        raise ControllerLoadError(expected(f"an activation among {sorted(ACTIVATION_NAMES)} in policy_kwargs",
                                           str(text)))
    return ACTIVATION_NAMES[m.group(1)]


#: One subspace of a Dict space's text, as SB3 writes it: gymnasium's
#: ``{'key': Box(-inf, inf, (6,), float64), …}`` or gym's ``OrderedDict([('key', Box(…)), …])``.
_SUBSPACE = re.compile(r"'((?:[^'\\]|\\.)*)'(?::|,)\s*(\w+)\(")
_SHAPE = re.compile(r"\((\d+(?:,\s*\d+)*),?\)\s*,\s*(\w+)\)")


def dict_layout(z: SB3Zip) -> tuple[tuple[str, int], ...]:
    """The keys and sizes of a Dict observation space in its stored order — the order SB3's
    ``CombinedExtractor`` flattens and concatenates them in — read from the space's text."""
    _, _, space = z.space("observation_space")
    text = space.get("spaces")
    text = text if isinstance(text, str) else ""
    found = list(_SUBSPACE.finditer(text))
    if not found:
        raise ControllerLoadError(expected("the keys of the Dict observation space in the SB3 zip",
                                           f"{str(space.get('spaces'))[:80]!r} in {z.path.name}"))
    layout = []
    for m, nxt in zip(found, [*found[1:], None]):
        body = text[m.end():nxt.start() if nxt else len(text)]
        shape = _SHAPE.search(body)
        if m.group(2) != "Box" or shape is None:
            raise ControllerLoadError(expected("a Box under every key of the Dict observations",
                                               f"{m.group(2)} under {m.group(1)!r} in {z.path.name}"))
        dims = [int(v) for v in shape.group(1).split(",")]
        if len(dims) == 3 and shape.group(2) == "uint8":
            raise ControllerLoadError(expected("vector observations under every key of the Dict observations",
                                               f"an image {dims} under {m.group(1)!r} in {z.path.name} "
                                               "(image observations are not supported)"))
        layout.append((m.group(1), int(np.prod(dims))))
    return tuple(layout)


def _refuse_unsupported(z: SB3Zip) -> tuple[int, np.ndarray, np.ndarray]:
    """Check the spaces and extractors; return (action size, low, high)."""
    obs_kind, obs_shape, obs_space = z.space("observation_space")
    if obs_kind == "Dict":  # MultiInputPolicy: each key flattened, concatenated (CombinedExtractor)
        dict_layout(z)
        obs_shape, obs_space = [1], {}
    elif obs_kind != "Box":
        raise ControllerLoadError(expected("a Box or Dict observation space", f"{obs_kind or '?'} observations "
                                           f"in {z.path.name} (discrete observations are not supported)"))
    # MlpPolicy flattens any Box (nn.Flatten: row-major, as the domain flattens what it
    # observes); SB3 divides an image Box (3-D uint8) by 255 first and reads it with a CNN.
    if not obs_shape or (len(obs_shape) == 3 and str(obs_space.get("dtype")) == "uint8" and cnn_prefix(z) is None):
        raise ControllerLoadError(expected("vector or matrix observations (a Box MlpPolicy flattens), or images "
                                           "read by SB3's NatureCNN", f"observations of shape {obs_shape} in "
                                           f"{z.path.name} without a NatureCNN extractor"))
    act_kind, act_shape, space = z.space("action_space")
    if act_kind == "Discrete":
        n = discrete_n(space)
        if n is None:
            raise ControllerLoadError(expected("a Discrete action space with n ≥ 1 in the SB3 zip", space.get("n")))
        _refuse_extractor(z)
        return 1, np.zeros(1), np.array([n - 1.0])
    if act_kind != "Box":
        raise ControllerLoadError(expected("Box or Discrete actions",
                                           f"{act_kind or '?'} actions in {z.path.name} (MultiDiscrete, MultiBinary and "
                                           "Dict action spaces are not supported)"))
    if not act_shape or len(act_shape) != 1:
        raise ControllerLoadError(expected("a 1-D Box action space in the SB3 zip", act_shape))
    _refuse_extractor(z)
    n_act = int(act_shape[0])
    return n_act, _parse_floats(space.get("low"), n_act), _parse_floats(space.get("high"), n_act)


def predict_rows(model: Any, observations: np.ndarray, shape: Sequence[int] | None = None) -> np.ndarray:
    """``model.predict(obs, deterministic=True)`` for each row alone, as SB3's own loop calls it:
    torch's forward is not batch-invariant (a row alone and the same row in a batch of four
    differ in the last bits), so a batched call would make each row's evidence depend on which
    rollouts shared its batch, and an audit in another layout would report honest rows as
    changed. ``shape``: the model's observation shape (the engine hands rows flattened)."""
    obs = np.asarray(observations, dtype=np.float32)
    if shape is not None and len(shape) > 1:
        obs = obs.reshape(len(obs), *shape)
    rows = []
    for row in obs[:, None]:
        out = model.predict(row, deterministic=True)
        rows.append(np.asarray(out[0] if isinstance(out, tuple) else out).reshape(1, -1))
    return np.concatenate(rows) if rows else np.zeros((0, 1))


def discrete_n(space: dict[str, Any]) -> int | None:
    """n of a Discrete space as SB3 writes it (an int, or its text: '4'); None if it is neither."""
    n = space.get("n")
    if isinstance(n, str) and n.strip().isdigit():
        n = int(n.strip())
    return n if isinstance(n, int) and not isinstance(n, bool) and n >= 1 else None


#: Where each family keeps the extractor its actor reads (PPO shares one, or keeps pi_ and vf_).
CNN_PREFIXES = ("pi_features_extractor.", "actor.features_extractor.", "q_net.features_extractor.",
                "quantile_net.features_extractor.", "features_extractor.")
_NATURE_KEYS = ("cnn.0.weight", "cnn.0.bias", "cnn.2.weight", "cnn.2.bias", "cnn.4.weight", "cnn.4.bias",
                "linear.0.weight", "linear.0.bias")


def cnn_prefix(z: SB3Zip) -> str | None:
    """The prefix of the actor's NatureCNN weights, or None (no extractor, or another one)."""
    declared = z.policy_kwargs.get("features_extractor_class")
    if declared is not None and not str(declared).endswith(".NatureCNN'>"):
        return None
    for prefix in CNN_PREFIXES:
        if all(prefix + k in z.state for k in _NATURE_KEYS):
            return prefix
    return None


def _refuse_extractor(z: SB3Zip) -> None:
    nature = cnn_prefix(z) is not None  # once, not per weight
    extractor = sorted(k for k in z.state if re.match(r"(actor\.|pi_|vf_|q_net\.|quantile_net\.)?features_extractor\.", k)
                       and not (nature and k.rpartition("features_extractor.")[2] in _NATURE_KEYS))
    if extractor:
        raise ControllerLoadError(expected("a policy with SB3's flatten feature extractor",
                                           f"a custom feature extractor with weights ({extractor[0]}) in {z.path.name}"))


def _quantile_mean(last: tuple[np.ndarray, np.ndarray], n_actions: int, z: SB3Zip) -> tuple[np.ndarray, np.ndarray]:
    """QR-DQN's last layer gives n_quantiles × n_actions outputs (``view(-1, n_quantiles, n)``:
    output q·n + a); its Q-value of action a is the mean over q. The mean is folded into one
    layer of n rows — each weight the correctly rounded sum (``math.fsum``, the same on every
    machine) over the quantiles, divided by their number — so the forward pass is an MLP's."""
    import math

    w, b = last
    n_quantiles = z.policy_kwargs.get("n_quantiles", z.data.get("n_quantiles"))
    if isinstance(n_quantiles, bool) or not isinstance(n_quantiles, int) or n_quantiles * n_actions != w.shape[0]:
        raise ControllerLoadError(expected(f"a QR-DQN head of n_quantiles × {n_actions} outputs",
                                           f"{w.shape[0]} outputs, n_quantiles {n_quantiles!r} in {z.path.name}"))
    wq = w.reshape(n_quantiles, n_actions, w.shape[1])
    bq = b.reshape(n_quantiles, n_actions)
    mean_w = np.array([[math.fsum(wq[:, a, h]) / n_quantiles for h in range(w.shape[1])] for a in range(n_actions)])
    mean_b = np.array([math.fsum(bq[:, a]) / n_quantiles for a in range(n_actions)])
    return mean_w, mean_b


def _discrete(z: SB3Zip, label: str, source: dict[str, Any], low: np.ndarray, high: np.ndarray) -> Any:
    """A Discrete(n) policy: its deterministic action is the argmax of the logits (PPO, A2C,
    TRPO: a Categorical head) or of the Q-values (DQN), as ``predict(deterministic=True)``."""
    st = z.state
    if "action_net.weight" in st and _actor_critic(st):
        act = _activation(z, "tanh")
        hidden = _sequential_layers(st, "mlp_extractor.shared_net") + _sequential_layers(st, "mlp_extractor.policy_net")
        head = (st["action_net.weight"], st["action_net.bias"])
        source["algorithm"] = "trpo" if "cg_max_steps" in z.data else "ppo/a2c"
    elif "q_net.q_net.0.weight" in st:  # DQN: q_net = Sequential(Linear, act, …, Linear)
        act = _activation(z, "relu")
        *hidden, head = _sequential_layers(st, "q_net.q_net")
        source["algorithm"] = "dqn"
    elif _is_ars(st):  # ARS on Discrete(n): the argmax of its logits
        *hidden_layers, (w, b, _) = _ars_layers(z)[0]
        layers = [*hidden_layers, (w, b, "identity")]
        source["algorithm"] = "ars"
        return MLPPolicy(layers, "argmax", low, high, name=label, source=source)
    elif "quantile_net.quantile_net.0.weight" in st:  # QR-DQN (sb3-contrib): argmax of the quantiles' mean
        act = _activation(z, "relu")
        *hidden, last = _sequential_layers(st, "quantile_net.quantile_net")
        head = _quantile_mean(last, int(high[0]) + 1, z)
        source["algorithm"] = "qrdqn"
    else:
        raise ControllerLoadError(expected("a PPO, A2C, TRPO, DQN or QR-DQN discrete policy",
                                           f"{z.policy_class or 'an unknown policy'} with weights {sorted(st)[:3]}"))
    layers = [(w, b, act) for w, b in hidden] + [(head[0], head[1], "identity")]
    return MLPPolicy(layers, "argmax", low, high, name=label, source=source)


def read_sb3_zip(path: str | Path, name: str | None = None) -> Any:
    """Our numpy controller of a SB3 zip (an MLPPolicy, or an LSTMPolicy), without unpickling;
    a ``MultiInputPolicy`` on Dict observations declares their layout (``observation_layout``)."""
    z = open_sb3_zip(path)
    policy = _read_policy(z, name)
    if z.space("observation_space")[0] == "Dict":
        layout = dict_layout(z)
        if sum(n for _, n in layout) != policy.observation_dim:
            raise ControllerLoadError(expected(f"a policy taking the {sum(n for _, n in layout)} components of its "
                                               "Dict observations", f"{policy.observation_dim} in {z.path.name}"))
        policy.observation_layout = layout
        policy.source["observation_layout"] = [list(pair) for pair in layout]
    return policy


def _with_cnn(z: SB3Zip, head: Any) -> Any:
    """``head`` behind the zip's NatureCNN when it reads images (the policy otherwise)."""
    prefix = cnn_prefix(z)
    if prefix is None:
        return head
    from clearance.policies.cnn import CNNPolicy, NatureCNN

    st = z.state
    _, shape, space = z.space("observation_space")
    if not shape or len(shape) != 3:
        raise ControllerLoadError(expected("images (C, H, W) for a NatureCNN policy", f"{shape} in {z.path.name}"))
    convs = [(st[f"{prefix}cnn.{i}.weight"], st[f"{prefix}cnn.{i}.bias"]) for i in (0, 2, 4)]
    extractor = NatureCNN(convs, (st[f"{prefix}linear.0.weight"], st[f"{prefix}linear.0.bias"]),
                          (shape[0], shape[1], shape[2]))
    normalize = bool(z.policy_kwargs.get("normalize_images", True)) and str(space.get("dtype")) == "uint8"
    head.source["image"] = {"shape": list(shape), "normalize_images": normalize, "extractor": "NatureCNN"}
    return CNNPolicy(extractor, head, (shape[0], shape[1], shape[2]), normalize_images=normalize, name=head.name,
                     source=head.source)


def _read_policy(z: SB3Zip, name: str | None) -> Any:
    return _with_cnn(z, _read_mlp(z, name))


def _read_mlp(z: SB3Zip, name: str | None) -> Any:
    n_act, low, high = _refuse_unsupported(z)
    cls, kwargs, st = z.policy_class, z.policy_kwargs, z.state
    source: dict[str, Any] = {"sb3_zip": z.path.name, "sb3_version": z.version, "policy_class": cls}
    label = name or z.path.stem
    squash = bool(kwargs.get("squash_output", False))
    if z.space("action_space")[0] == "Discrete":
        return _discrete(z, label, source, low, high)
    if "lstm_actor.weight_ih_l0" in st:
        return _recurrent(z, label, source, low, high)
    if "action_net.weight" in st and _actor_critic(st):  # PPO, A2C, TRPO
        act = _activation(z, "tanh")
        hidden = _sequential_layers(st, "mlp_extractor.shared_net") + _sequential_layers(st, "mlp_extractor.policy_net")
        layers = [(w, b, act) for w, b in hidden] + [(st["action_net.weight"], st["action_net.bias"], "identity")]
        output, source["algorithm"] = ("tanh_scale" if squash else "clip"), ("trpo" if "cg_max_steps" in z.data else "ppo/a2c")
    elif _is_ars(st):
        layers, squash = _ars_layers(z)
        output, source["algorithm"] = ("tanh_scale" if squash else "clip"), "ars"
    elif "actor.latent_pi.0.weight" in st or "actor.mu.weight" in st:  # SAC, TQC
        act = _activation(z, "relu")
        hidden = _sequential_layers(st, "actor.latent_pi")
        if "actor.mu.weight" in st:
            mu = [(st["actor.mu.weight"], st["actor.mu.bias"], "identity")]
        else:  # gSDE: mu = Sequential(Linear, Hardtanh(−clip_mean, clip_mean))
            clip_mean = float(kwargs.get("clip_mean", 2.0))
            (w, b), = _sequential_layers(st, "actor.mu")
            mu = [(w, b, f"hardtanh:{clip_mean}" if clip_mean > 0 else "identity")]
        layers = [(w, b, act) for w, b in hidden] + mu
        output, source["algorithm"] = "tanh_scale", ("tqc" if ".tqc." in cls else "sac")
    elif "actor.mu.0.weight" in st:  # TD3, DDPG: Sequential ending in Tanh
        act = _activation(z, "relu")
        seq = _sequential_layers(st, "actor.mu")
        layers = [(w, b, act) for w, b in seq[:-1]] + [(seq[-1][0], seq[-1][1], "identity")]
        output, source["algorithm"] = "tanh_scale", "td3"  # DDPG is TD3's policy class
    else:
        raise ControllerLoadError(expected("a PPO, A2C, TRPO, SAC, TQC, TD3, DDPG, ARS or RecurrentPPO MlpPolicy",
                                           f"{cls or 'an unknown policy'} with weights {sorted(st)[:3]}"))
    return MLPPolicy(layers, output, low, high, name=label, source=source)


def _actor_critic(state: dict[str, np.ndarray]) -> bool:
    """PPO, A2C, TRPO: a value head beside the action head (with no hidden layer — a CnnPolicy's
    default ``net_arch=[]`` — its mlp_extractor holds no weights)."""
    return "value_net.weight" in state or any(k.startswith("mlp_extractor.") for k in state)


def _is_ars(state: dict[str, np.ndarray]) -> bool:
    """ARS's actor: ``action_net`` alone, with no value head (PPO's own ``action_net`` has one)."""
    return ("action_net.0.weight" in state or "action_net.weight" in state) and not _actor_critic(state)


def _version(text: str) -> tuple[int, ...]:
    """``1.6.2`` → (1, 6, 2); what is not a version reads as the newest (``?`` → (99,))."""
    parts = re.match(r"(\d+)\.(\d+)", text)
    return (int(parts.group(1)), int(parts.group(2))) if parts else (99,)


def _ars_layers(z: SB3Zip) -> tuple[list[tuple[np.ndarray, np.ndarray, str]], bool]:
    """ARS's layers and whether its Box output is squashed (tanh, rescaled to the bounds).

    sb3-contrib ≥ 1.7 builds every ARS actor as ``Sequential(Linear, act, …, Linear[, Tanh])``
    (``action_net.K.weight``; ``ARSLinearPolicy`` is the MLP with no hidden layer and, by
    default, no bias). Up to 1.6 ``ARSLinearPolicy`` held a bare ``nn.Linear``
    (``action_net.weight``, no bias by default; ``Sequential(Linear, Tanh)`` when squashed),
    and ``ARSPolicy``'s Box MLP always ended in Tanh, squashed or not: unsquashed, its
    ``predict`` clips that tanh to the bounds. ``squash_output`` defaults as each class's:
    ``ARSPolicy`` squashes, ``ARSLinearPolicy`` does not."""
    st, cls = z.state, z.policy_class
    linear = cls.endswith("ARSLinearPolicy")
    squash = bool(z.policy_kwargs.get("squash_output", not linear))
    if "action_net.weight" in st:
        seq = [(st["action_net.weight"], st.get("action_net.bias", np.zeros(st["action_net.weight"].shape[0])))]
    else:
        seq = _sequential_layers(st, "action_net")
    act = _activation(z, "relu")
    always_tanh = not linear and not squash and _version(z.version) < (1, 7) \
        and z.space("action_space")[0] == "Box"
    last = "tanh" if always_tanh else "identity"
    return [(w, b, act) for w, b in seq[:-1]] + [(seq[-1][0], seq[-1][1], last)], squash


def _recurrent(z: SB3Zip, label: str, source: dict[str, Any], low: np.ndarray, high: np.ndarray) -> Any:
    from clearance.policies.recurrent import LSTMPolicy

    st = z.state
    lstm: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    while f"lstm_actor.weight_ih_l{len(lstm)}" in st:
        k = len(lstm)
        lstm.append((st[f"lstm_actor.weight_ih_l{k}"], st[f"lstm_actor.weight_hh_l{k}"],
                     st[f"lstm_actor.bias_ih_l{k}"], st[f"lstm_actor.bias_hh_l{k}"]))
    act = _activation(z, "tanh")
    hidden = _sequential_layers(st, "mlp_extractor.shared_net") + _sequential_layers(st, "mlp_extractor.policy_net")
    layers = [(w, b, act) for w, b in hidden] + [(st["action_net.weight"], st["action_net.bias"], "identity")]
    squash = bool(z.policy_kwargs.get("squash_output", False))
    head = MLPPolicy(layers, "tanh_scale" if squash else "clip", low, high, name=label)
    source["algorithm"] = "recurrent-ppo"
    return LSTMPolicy(lstm, head, name=label, source=source)
