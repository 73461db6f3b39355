"""Pixel policies: SB3's ``NatureCNN`` feature extractor in the portable forward pass.

SB3's ``CnnPolicy`` (and ``MultiInputPolicy``'s image keys) read a uint8 image as
``obs.float() / 255`` in channel-first order — an environment's channel-last frames are
transposed first (``VecTransposeImage``), a frame stack's frames side by side on the channel
axis — then ``NatureCNN``: Conv(8×8, stride 4) → ReLU → Conv(4×4, 2) → ReLU → Conv(3×3, 1) → ReLU
→ Flatten → Linear → ReLU. The features feed the same heads as an MLP policy's.

Each convolution is one product of its patches (im2col: every output position's C·kh·kw inputs
in (channel, row, column) order, torch's weight layout) with the flattened kernels, computed as
:func:`clearance.policies.arithmetic.matmul`'s exact product: a patch's result depends only on
that patch, so a row's actions are bitwise the same in any batch and on any machine, as the
MLP's are. The strides are NatureCNN's (they are not in the weights): the shapes the image
gives must meet the linear layer's input, or the zip is refused.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from clearance.errors import ControllerLoadError, expected
from clearance.policies import arithmetic

#: NatureCNN's strides, layer by layer.
STRIDES = (4, 2, 1)


class ConvLayer:
    """One Conv2d (no padding) + ReLU as an exact product of patches with kernels."""

    def __init__(self, weight: np.ndarray, bias: np.ndarray, stride: int) -> None:
        if weight.ndim != 4 or bias.shape != (weight.shape[0],):
            raise ControllerLoadError(expected("conv weights (out, in, kh, kw) and bias (out,)",
                                               (weight.shape, bias.shape)))
        self.out_channels, self.in_channels, self.kh, self.kw = weight.shape
        self.stride = int(stride)
        self.weights = arithmetic.Weights(weight.reshape(self.out_channels, -1).T)
        self.bias = np.asarray(bias, dtype=np.float64)

    def output_size(self, h: int, w: int) -> tuple[int, int]:
        return (h - self.kh) // self.stride + 1, (w - self.kw) // self.stride + 1

    def __call__(self, x: np.ndarray, forward: str, nonnegative: bool) -> np.ndarray:
        """x (B, C, H, W) → ReLU(conv(x)) (B, out, H', W')."""
        b, _, h, w = x.shape
        ho, wo = self.output_size(h, w)
        windows = np.lib.stride_tricks.sliding_window_view(x, (self.kh, self.kw), axis=(2, 3))
        windows = windows[:, :, ::self.stride, ::self.stride][:, :, :ho, :wo]  # (B, C, H', W', kh, kw)
        patches = np.ascontiguousarray(windows.transpose(0, 2, 3, 1, 4, 5)).reshape(b * ho * wo, -1)
        y = arithmetic.matmul(patches, self.weights, forward, nonnegative, overwrite=True)
        y += self.bias
        np.maximum(y, 0.0, out=y)
        return y.reshape(b, ho, wo, self.out_channels).transpose(0, 3, 1, 2)


class NatureCNN:
    """The extractor: three ConvLayers, flattened in torch's (C, H, W) order, Linear + ReLU."""

    def __init__(self, convs: Sequence[tuple[np.ndarray, np.ndarray]], linear: tuple[np.ndarray, np.ndarray],
                 image_shape: tuple[int, int, int]) -> None:
        if len(convs) != len(STRIDES):
            raise ControllerLoadError(expected(f"NatureCNN's {len(STRIDES)} convolutions", len(convs)))
        self.layers = [ConvLayer(w, b, s) for (w, b), s in zip(convs, STRIDES)]
        c, h, w = image_shape
        if self.layers[0].in_channels != c:
            raise ControllerLoadError(expected(f"a first convolution over the image's {c} channels",
                                               self.layers[0].in_channels))
        for layer in self.layers:
            h, w = layer.output_size(h, w)
        flat = self.layers[-1].out_channels * h * w
        if h < 1 or w < 1 or linear[0].shape[1] != flat:
            raise ControllerLoadError(expected(f"NatureCNN's strides {STRIDES} over a {image_shape} image "
                                               f"({flat} features into its linear layer)",
                                               f"a linear layer of {linear[0].shape[1]} inputs"))
        self.linear = arithmetic.Weights(linear[0].T)
        self.linear_bias = np.asarray(linear[1], dtype=np.float64)
        self.features_dim = int(linear[0].shape[0])

    def __call__(self, x: np.ndarray, forward: str) -> np.ndarray:
        """x (B, C, H, W), already scaled → (B, features_dim)."""
        for k, layer in enumerate(self.layers):
            x = layer(x, forward, nonnegative=k > 0)  # after a ReLU, inputs are ≥ 0
        y = arithmetic.matmul(np.ascontiguousarray(x).reshape(len(x), -1), self.linear, forward, True, overwrite=True)
        y += self.linear_bias
        return np.maximum(y, 0.0, out=y)


def check_layout(env_shape: Sequence[int], frames: int, image_shape: tuple[int, ...]) -> tuple[tuple[int, ...], int]:
    """``frames`` observations of ``env_shape``, refused unless SB3's own wrappers (the stack,
    then the transpose) would make them the policy's (C, H, W) image."""
    env, k = tuple(int(v) for v in env_shape), int(frames)
    c, h, w = image_shape
    if len(env) == 3 and (env[:2] == (h, w) and env[2] * k == c or env[1:] == (h, w) and env[0] * k == c):
        return env, k
    raise ControllerLoadError(expected(f"observations SB3 stacks and transposes into the policy's {tuple(image_shape)} "
                                       "image", f"{k} × {env}"))


def policy_images(observations: np.ndarray, env_shape: tuple[int, ...], frames: int,
                  image_shape: tuple[int, ...]) -> np.ndarray:
    """Flattened rows of ``frames`` × ``env_shape`` → (B, C, H, W) float32 pixels: channel-last
    frames stacked on their channel axis (``VecFrameStack``), then transposed (``VecTransposeImage``)."""
    x = np.asarray(observations, dtype=np.float32).reshape(len(observations), frames, *env_shape)
    if env_shape[-1] * frames == image_shape[0] and tuple(env_shape[:2]) == tuple(image_shape[1:]):
        return x.transpose(0, 2, 3, 1, 4).reshape(len(x), *env_shape[:2], -1).transpose(0, 3, 1, 2)
    return x.reshape(len(x), *image_shape)


class CNNPolicy:
    """A pixel policy: the image as SB3 preprocesses it, NatureCNN, then ``head`` (an MLPPolicy
    on the features). Rows arrive flattened in the environment's layout: ``env_shape``
    (H, W, C) channel-last or (C, H, W) channel-first, ``frames`` of them side by side (a
    frame stack, oldest first) — stacked on the channel axis as ``VecFrameStack`` stacks them."""

    def __init__(self, extractor: NatureCNN, head: Any, image_shape: tuple[int, int, int], *,
                 normalize_images: bool = True, name: str = "cnn", source: dict[str, Any] | None = None) -> None:
        self.extractor, self.head = extractor, head
        self.image_shape = tuple(int(v) for v in image_shape)  # (C, H, W), as the policy reads it
        self.normalize_images = normalize_images
        self.observation_dim = int(np.prod(self.image_shape))
        self.action_dim = head.action_dim
        if getattr(head, "action_space", None) is not None:
            self.action_space = head.action_space
        self.name, self.source = name, source or {}
        self.forward = head.forward
        self.env_shape: tuple[int, ...] = self.image_shape
        self.frames = 1

    def set_forward(self, forward: str) -> None:
        self.head.set_forward(forward)
        self.forward = forward

    def read_as(self, env_shape: Sequence[int], frames: int = 1) -> None:
        """Read rows laid out as ``frames`` observations of ``env_shape`` (:func:`check_layout`)."""
        self.env_shape, self.frames = check_layout(env_shape, frames, self.image_shape)

    def images(self, observations: np.ndarray) -> np.ndarray:
        """Rows → (B, C, H, W) float32, as SB3 hands them to the extractor."""
        x = policy_images(observations, self.env_shape, self.frames, self.image_shape)
        if self.normalize_images:
            x = x / np.float32(255.0)  # float32 division, correctly rounded: torch's obs.float() / 255
        return x

    def act(self, observations: np.ndarray, generators: Any = None) -> np.ndarray:
        features = self.extractor(self.images(observations).astype(np.float64), self.forward)
        return self.head.act(features, generators)
