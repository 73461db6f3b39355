"""Built-in landing controllers, vectorized over a batch of observations.

- ``heuristic`` — Gymnasium's ``heuristic`` for the continuous lander, on a batch.
- ``tuned-heuristic`` — the same, but it holds altitude while lateral speed and tilt are
  large: hover target raised by 1.0·|vx| + 0.25·|θ|. Under ``paper`` it lands safely
  close to the p0 = 0.95 boundary, which makes it the natural demo.
- ``expert-heuristic`` — the same law with its gains found by a random search under
  ``paper`` (60 proposals of 200 rollouts each, master seed 4242, disjoint from the study's
  seeds): it descends a little faster (hover target lowered by 0.021), damps rotation less
  (0.51 instead of 1.0) and raises the hover target more with |x| (0.65 instead of 0.55).
  On 1000 fresh rollouts (seed 77) it lands safely 994 times, against 953 for
  ``tuned-heuristic``: the demonstrator of the warm-started safe zoo.
- ``expert-heuristic-2`` — a second search round from ``expert-heuristic`` (45 proposals
  of 2 gains, σ 0.15, on 300 rollouts of master seed 4243): stronger rotation control
  (0.79), a tighter tilt limit (0.37), a gentler hover gain (0.46). On 1000 fresh rollouts
  (seed 78): 997 safe, against 990 for ``expert-heuristic``.
- ``random`` — uniform actions from the rollout's own generator.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np

from clearance.domains.base import ActionSpace
from clearance.domains.random_action import RandomAction


def targets(s: np.ndarray, g: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """(angle_todo, hover_todo) of Gymnasium's heuristic for a batch of observations ``s`` under
    gains ``g`` — what the continuous and the discrete laws both act on (after touchdown: no
    turning, and a hover that only damps the descent)."""
    angle_targ = np.clip(s[:, 0] * g["ax"] + s[:, 2] * g["avx"], -g["amax"], g["amax"])
    hover_targ = g["hx"] * np.abs(s[:, 0]) + g["vx_hold"] * np.abs(s[:, 2]) + g["th_hold"] * np.abs(s[:, 4]) - g["sink"]
    angle_todo = (angle_targ - s[:, 4]) * g["ka"] - s[:, 5] * g["kw"]
    hover_todo = (hover_targ - s[:, 1]) * g["kh"] - s[:, 3] * g["kv"]
    contact = (s[:, 6] > 0) | (s[:, 7] > 0)
    return np.where(contact, 0.0, angle_todo), np.where(contact, -s[:, 3] * 0.5, hover_todo)


class HeuristicController:
    """Gymnasium's PID-like landing heuristic (continuous actions), batched; its gains are data.

    One law for every heuristic built-in: a subclass changes ``GAINS`` only. Its identity is
    declared (``policies/builtin_identity.py``): the law's name and version with the gains, so
    a change to what this law computes must raise ``LAW_VERSION``.
    """

    name = "heuristic"
    LAW, LAW_VERSION = "lunar-lander/heuristic", 1
    observation_dim = 8
    action_dim = 2
    #: Gains of angle_targ = clip(ax·x + avx·vx, ±amax), hover_targ = hx·|x| + vx_hold·|vx| +
    #: th_hold·|θ| − sink, angle_todo = ka·(angle_targ − θ) − kw·ω, hover_todo = kh·(hover_targ − y) − kv·vy.
    #: These are Gymnasium's (``gymnasium.envs.box2d.lunar_lander.heuristic``).
    GAINS = {"ax": 0.5, "avx": 1.0, "amax": 0.4, "hx": 0.55, "vx_hold": 0.0, "th_hold": 0.0, "sink": 0.0,
             "ka": 0.5, "kw": 1.0, "kh": 0.5, "kv": 0.5}

    def act(self, observations: np.ndarray, generators: Sequence[np.random.Generator] | None = None) -> np.ndarray:
        angle_todo, hover_todo = targets(np.asarray(observations, dtype=np.float64), self.GAINS)
        return np.clip(np.stack([hover_todo * 20 - 1, -angle_todo * 20], axis=1), -1, 1)


class TunedHeuristicController(HeuristicController):
    """Holds altitude while lateral speed and tilt are large (see the module docstring)."""

    name = "tuned-heuristic"
    GAINS = {**HeuristicController.GAINS, "vx_hold": 1.0, "th_hold": 0.25}


class ExpertHeuristicController(HeuristicController):
    """The heuristic's law with searched gains (see the module docstring)."""

    name = "expert-heuristic"
    GAINS = {"ax": 0.4865693384003353, "avx": 1.0, "amax": 0.4, "hx": 0.6542314987212792, "vx_hold": 1.0,
             "th_hold": 0.21866558958204238, "sink": -0.020964951941029104, "ka": 0.5756705072004897,
             "kw": 0.5142728785300017, "kh": 0.5, "kv": 0.5}


class SecondExpertHeuristicController(HeuristicController):
    """``expert-heuristic``'s law with the gains of the second search round."""

    name = "expert-heuristic-2"
    GAINS = {"ax": 0.4865693384003353, "avx": 0.939642154474465, "amax": 0.37118774636739166,
             "hx": 0.6581412530169718, "vx_hold": 1.0, "th_hold": 0.21866558958204238, "sink": -0.02293035129807345,
             "ka": 0.7909314283352452, "kw": 0.5142728785300017, "kh": 0.4613076219172994, "kv": 0.5}


class DiscreteHeuristicController:
    """Gymnasium's heuristic for the discrete lander (engines off, left, main, right: 0–3), with
    the gains of a continuous heuristic: the same targets, then Gymnasium's discrete choice —
    main engine when hovering matters more than turning, else the side engine that turns."""

    observation_dim = 8
    action_dim = 1
    action_space = ActionSpace("discrete", n=4)
    LAW, LAW_VERSION = "lunar-lander/discrete-heuristic", 1
    #: The continuous heuristic whose gains this one uses.
    GAINS = HeuristicController.GAINS

    def act(self, observations: np.ndarray, generators: Sequence[np.random.Generator] | None = None) -> np.ndarray:
        angle_todo, hover_todo = targets(np.asarray(observations, dtype=np.float64), self.GAINS)
        a = np.where(angle_todo > 0.05, 1, 0)
        a = np.where(angle_todo < -0.05, 3, a)
        a = np.where((hover_todo > np.abs(angle_todo)) & (hover_todo > 0.05), 2, a)
        return a.astype(np.float64)[:, None]


def discrete(continuous: type) -> type:
    """The discrete heuristic with ``continuous``'s gains, named as it is (``continuous`` is a base
    too, its ``act`` shadowed; the declared identity holds the discrete law and those gains)."""
    return type(f"Discrete{continuous.__name__}", (DiscreteHeuristicController, continuous),
                {"GAINS": getattr(continuous, "GAINS"), "name": getattr(continuous, "name"), "__doc__": f"{continuous.__doc__} (discrete engines)"})


#: ``random`` of the continuous lander: each engine's throttle uniform in −1 … 1.
random_continuous = functools.partial(RandomAction, ActionSpace("box", dim=2), np.full(2, -1.0), np.full(2, 1.0))
#: ``random`` of the discrete lander: one of its four engines (0 off, 1 left, 2 main, 3 right).
random_discrete = functools.partial(RandomAction, ActionSpace("discrete", n=4))
