"""The generic perturbations of a ``gym:`` domain: what the controller sees (sensor noise, a
camera's noise and brightness) and what its actions become (gain, bias, delay). The judged
record always holds the true observations."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from clearance.conditions import Fixed, ParameterRange

GENERIC = {
    "obs_noise": ParameterRange(0.0, 10.0, description="std of Gaussian noise on every observation component"),
    "action_gain": ParameterRange(0.0, 10.0, description="a Box action becomes gain·a + bias"),
    "action_bias": ParameterRange(-10.0, 10.0, description="added to every Box action component"),
    "action_delay": ParameterRange(0.0, 50.0, description="steps between an action and its effect (an integer)"),
}
#: Perturbations of image observations only (what a camera delivers: clipped, whole pixel levels).
IMAGE = {
    "image_noise": ParameterRange(0.0, 255.0, description="std of Gaussian noise on every pixel, in pixel levels"),
    "image_brightness": ParameterRange(0.0, 10.0, description="factor on every pixel (1: as rendered)"),
}
NOMINAL = {"obs_noise": Fixed(0.0), "action_gain": Fixed(1.0), "action_bias": Fixed(0.0), "action_delay": Fixed(0.0)}


class Perturbations:
    """One rollout's perturbations, read from its conditions once at its start.

    ``noise``: the sensor noise's std, a number or one per component (``obs_noise.KEY``);
    ``image``: whether observations are camera frames; ``box``: the action Box's (shape, dtype),
    None for ``Discrete``; ``zero``: the action a delay applies before the first one arrives."""

    def __init__(self, conditions: Mapping[str, Any], noise: Any, image: bool, box: tuple[Any, Any] | None,
                 zero: Any, rng: np.random.Generator) -> None:
        self._noise, self._rng, self._box = noise, rng, box
        self._noisy = bool(np.any(np.asarray(noise) > 0))  # once a rollout, not every step
        self._image = (float(conditions.get("image_noise", 0.0)), float(conditions.get("image_brightness", 1.0))) \
            if image else None
        self._camera_on = self._image is not None and self._image != (0.0, 1.0)
        self._gain, self._bias = float(conditions.get("action_gain", 1.0)), float(conditions.get("action_bias", 0.0))
        self._pending = [zero] * int(round(float(conditions.get("action_delay", 0.0))))

    def observe(self, flat: Any) -> np.ndarray:
        """What the controller sees of a (flattened) true observation."""
        if self._camera_on:
            return self._camera(flat)
        seen = np.asarray(flat, dtype=np.float32).reshape(-1)
        if self._noisy:  # a scalar std, or one per component (obs_noise.KEY)
            seen = seen + self._rng.normal(0.0, self._noise, size=seen.shape).astype(np.float32)
        return seen

    def _camera(self, obs: Any) -> np.ndarray:
        """An image as a perturbed camera delivers it: brightness, noise, clipped, whole levels."""
        noise, brightness = self._image or (0.0, 1.0)
        pixels = np.asarray(obs, dtype=np.float64).reshape(-1) * brightness
        if noise > 0:
            pixels += self._rng.normal(0.0, noise, size=pixels.shape)
        return np.rint(np.clip(pixels, 0.0, 255.0)).astype(np.float32)

    def act(self, action: np.ndarray) -> Any:
        """The action the environment gets this step for the controller's ``action`` row."""
        applied = self._scaled(action)
        if self._pending:
            self._pending.append(applied)
            applied = self._pending.pop(0)
        return applied

    def _scaled(self, action: np.ndarray) -> Any:
        if self._box is None:
            return int(action[0])
        shape, dtype = self._box
        if self._gain == 1.0 and self._bias == 0.0:  # gain·a + bias in one call: a, its −0.0 made +0.0
            return np.add(action, dtype.type(0.0), dtype=dtype).reshape(shape)
        return (np.asarray(action, dtype=np.float64) * self._gain + self._bias).reshape(shape).astype(dtype)
