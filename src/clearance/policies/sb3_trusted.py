"""SB3's own loader under ``--trust-model-code``: the zip's pickled code runs, in the controller process.

The algorithm class comes from the zip's policy class (sb3-contrib's when it saved it); the
spaces are passed as ``custom_objects`` so a gym-era zip loads without gym; a HER zip loads
without its environment and no replay buffer is built. Every call runs one row at a time
(``predict_rows``): torch's forward is not batch-invariant.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from clearance._imports import optional_import
from clearance.errors import ControllerLoadError, expected
from clearance.policies.sb3 import SB3Zip, _refuse_unsupported, cnn_prefix, dict_layout, open_sb3_zip, predict_rows


#: The algorithm class SB3 (or sb3-contrib) loads a zip with, by its policy class and fields.
def _algorithm_class(z: SB3Zip) -> Any:
    cls = z.policy_class
    try:
        if cls.startswith("sb3_contrib."):
            import sb3_contrib as contrib

            for key, algo in ((".recurrent.", "RecurrentPPO"), (".tqc.", "TQC"), (".ars.", "ARS"),
                              (".qrdqn.", "QRDQN"), (".crossq.", "CrossQ")):
                if key in cls:
                    return getattr(contrib, algo)
            if "cg_max_steps" in z.data:
                return contrib.TRPO
        import stable_baselines3 as sb3
    except ImportError as exc:
        raise ControllerLoadError(expected(f"the library that saved {z.path.name} installed for --trust-model-code",
                                           f"no module {exc.name}")) from None
    if ".sac." in cls:
        return sb3.SAC
    if ".td3." in cls:
        return sb3.DDPG if "ddpg" in z.path.name.lower() else sb3.TD3
    if "cg_max_steps" in z.data:
        return optional_import("sb3_contrib", "loading a TRPO zip with --trust-model-code", None,
                               ControllerLoadError).TRPO
    return sb3.PPO if "clip_range" in z.data else sb3.A2C


class TrustedSB3Controller:
    """SB3's own loader and ``predict(deterministic=True)`` (runs the zip's pickled code).

    The algorithm class comes from the zip's policy class (sb3-contrib's when it saved it);
    the spaces are passed as ``custom_objects`` so a gym-era zip loads without gym. A
    recurrent policy keeps SB3's LSTM state per slot and passes its episode starts. Every call
    runs one row at a time (``predict_rows``): torch's forward is not batch-invariant.
    """

    def __init__(self, path: str | Path, domain: Any = None) -> None:
        z = open_sb3_zip(path)
        n_act, low, high = _refuse_unsupported(z)
        algo = _algorithm_class(z)
        # A HER zip cannot load without its environment (HerReplayBuffer wants one), and any
        # off-policy zip would allocate its whole buffer: evaluation needs neither.
        custom: dict[str, Any] = {"lr_schedule": lambda _: 0.0, "learning_rate": 0.0, "clip_range": lambda _: 0.0,
                                  "delta_std_schedule": lambda _: 0.0, "replay_buffer_class": None,
                                  "replay_buffer_kwargs": {}, "buffer_size": 1}
        dict_obs = z.space("observation_space")[0] == "Dict"
        if domain is not None:
            obs_space, custom["action_space"] = _domain_spaces(z, low, high)
            if not dict_obs:  # a Dict space is the zip's own (its keys are the layout)
                custom["observation_space"] = obs_space
        try:
            self.model = algo.load(str(path), device="cpu", custom_objects=custom)
        except Exception as exc:  # noqa: BLE001 - SB3 raises anything a pickle can
            raise ControllerLoadError(expected(f"a zip that {algo.__name__}.load reads",
                                               f"{z.path.name} ({exc.__class__.__name__}: {str(exc)[:200]})")) from None
        #: Of Dict observations: the keys, sizes and shapes each flattened row is cut back into.
        self.observation_layout = dict_layout(z) if dict_obs else None
        self._shapes = {k: s.shape for k, s in self.model.observation_space.spaces.items()} if dict_obs else {}
        self.observation_dim = sum(n for _, n in self.observation_layout) if self.observation_layout else \
            int(np.prod(self.model.observation_space.shape))
        self.action_dim = int(self.model.action_space.shape[0]) if self.model.action_space.shape else 1
        self._recurrent = algo.__name__ == "RecurrentPPO"
        self._states: dict[int, Any] = {}
        shape = tuple(self.model.observation_space.shape or ())
        #: An image policy's rows: (the environment's shape, frames stacked); set by read_as.
        self._image: tuple[tuple[int, ...], int] | None = (shape, 1) if cnn_prefix(z) is not None and len(shape) == 3 \
            else None
        if self._image is not None:
            self.read_as = self._read_as
        if self._recurrent:
            self.reset = self._reset

    def _read_as(self, env_shape: Sequence[int], frames: int = 1) -> None:
        from clearance.policies.cnn import check_layout

        self._image = check_layout(env_shape, frames, tuple(self.model.observation_space.shape))

    def _reset(self, slots: Sequence[int]) -> None:
        for s in slots:
            self._states[s] = None

    def act(self, observations: np.ndarray, generators: Sequence[np.random.Generator] | None = None,
            slots: Sequence[int] | None = None) -> np.ndarray:
        if self.observation_layout is not None:
            return self._predict_dicts(np.asarray(observations, dtype=np.float32))
        if self._image is not None:  # the images SB3 would see: stacked, channel-first (it divides by 255 itself)
            from clearance.policies.cnn import policy_images

            env_shape, frames = self._image
            pixels = policy_images(observations, env_shape, frames, tuple(self.model.observation_space.shape))
            return predict_rows(self.model, pixels.reshape(len(pixels), -1), self.model.observation_space.shape)
        if not self._recurrent:
            return predict_rows(self.model, observations, self.model.observation_space.shape)
        obs = np.asarray(observations, dtype=np.float32).reshape(len(observations), *self.model.observation_space.shape)
        out = []
        for b, s in enumerate(slots if slots is not None else range(len(obs))):
            state = self._states.get(s)
            action, self._states[s] = self.model.predict(obs[b:b + 1], state=state, deterministic=True,
                                                         episode_start=np.array([state is None]))
            out.append(np.asarray(action)[0])
        return np.asarray(out)


    def _predict_dicts(self, obs: np.ndarray) -> np.ndarray:
        """``predict`` of each row cut back into the dict SB3 reads (one row at a time, as above)."""
        rows = []
        for row in obs:
            parts, at = {}, 0
            for key, size in self.observation_layout or ():
                parts[key], at = row[at:at + size].reshape(1, *self._shapes[key]), at + size
            rows.append(np.asarray(self.model.predict(parts, deterministic=True)[0]).reshape(1, -1))
        return np.concatenate(rows) if rows else np.zeros((0, 1))


def _domain_spaces(z: SB3Zip, low: np.ndarray, high: np.ndarray) -> tuple[Any, Any]:
    """Gymnasium spaces standing in for the zip's pickled ones (a gym-era zip's name ``gym``): the
    policy's own observation shape (which a time feature or frame stack makes the domain's plus
    more), the action bounds it records."""
    from gymnasium import spaces

    shape = z.space("observation_space")[1]
    inf = np.full(int(np.prod(shape)) if shape else 1, np.inf, dtype=np.float32)
    return (spaces.Box(-inf, inf, dtype=np.float32),
            spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32))
