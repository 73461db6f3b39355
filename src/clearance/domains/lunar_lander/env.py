"""Gymnasium LunarLander-v3 (continuous, or its four discrete engines) driven by an operating condition ζ.

The only code, with its siblings, that knows LunarLander. Facts it relies on, read from
Gymnasium's ``lunar_lander.py``:

- gravity and ``enable_wind`` are read in ``reset`` (the Box2D world is rebuilt there);
- engine power is the module constants ``MAIN_ENGINE_POWER`` / ``SIDE_ENGINE_POWER``,
  read at every ``step``; a thrust *gain* scales those (the throttle maps affinely to
  50–100 % and saturates, so scaling the action would not scale the thrust);
- the leg-contact flag ``ground_contact`` is a latch that any ``EndContact`` clears,
  even while the leg still touches another terrain edge, so contact during the touchdown
  window is recomputed from the Box2D contact list;
- the observation is the true state; sensor noise is added here, only to what the
  controller sees;
- a steered rollout (``steer``) draws through ``nuisance.DrawFeed``, which stands in for
  ``np_random`` from the reset on: every draw by its role, the dispersion moved or not.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from clearance.domains.base import EpisodeOutcome
from clearance.domains.lunar_lander.nuisance import BINS, DrawFeed, dispersion_bin
from clearance.domains.nuisance import NUISANCE_KEY, Steering

#: Steps of the touchdown window T … T+24 (0.5 s at 50 FPS) for the contact indicators.
CONTACT_WINDOW = 25
#: Gymnasium's TimeLimit for LunarLander-v3.
MAX_EPISODE_STEPS = 1000


def _lunar_module() -> Any:
    from gymnasium.envs.box2d import lunar_lander

    return lunar_lander


class LunarLanderSimulator:
    """One reusable LunarLander slot: reset to ζ, step, read the touchdown record."""

    def __init__(self, render_mode: str | None = None, continuous: bool = True) -> None:
        ll = _lunar_module()
        self._ll = ll
        self.continuous = continuous
        # Discrete: the four engines of LunarLander-v3; the gains scale their power just the same
        # (step reads MAIN_ENGINE_POWER / SIDE_ENGINE_POWER for both kinds of action).
        self.env = ll.LunarLander(render_mode=render_mode, continuous=continuous)
        self._main_power = ll.MAIN_ENGINE_POWER
        self._side_power = ll.SIDE_ENGINE_POWER
        # World ↔ normalized observation units (the constants Gymnasium's step uses).
        self._half_w = ll.VIEWPORT_W / ll.SCALE / 2
        self._half_h = ll.VIEWPORT_H / ll.SCALE / 2
        self._fps = ll.FPS
        self._leg_down = ll.LEG_DOWN / ll.SCALE
        self._seen = np.zeros(8, dtype=np.float32)
        self._steering: Steering | None = None
        self._feed: DrawFeed | None = None
        self._sparse = False

    # -- episode ------------------------------------------------------------------
    def start(self, conditions: Mapping[str, Any], env_seed: int, noise_rng: np.random.Generator) -> np.ndarray:
        env = self.env
        env.gravity = float(conditions.get("gravity", -10.0))
        env.enable_wind = bool(conditions.get("enable_wind", False))
        env.wind_power = float(conditions.get("wind_power", 15.0))
        env.turbulence_power = float(conditions.get("turbulence_power", 1.5))
        self._main_gain = float(conditions.get("main_engine_gain", 1.0))
        self._side_gain = float(conditions.get("side_engine_gain", 1.0))
        self._noise_std = float(conditions.get("sensor_noise", 0.0))
        self._noise_rng = noise_rng
        self._feed = None
        if self._steering is None:
            obs, _ = env.reset(seed=int(env_seed))
        else:  # the generator reset(seed=env_seed) would make, behind the feed that names each draw
            from gymnasium.utils import seeding

            self._feed = DrawFeed(seeding.np_random(int(env_seed))[0], self._steering)
            self._steering = None
            env.np_random = self._feed
            obs, _ = env.reset(seed=None)
        if conditions.get("initial_state", False):
            obs = self._set_initial_state(
                conditions["x0"], conditions["y0"], conditions["vx0"], conditions["vz0"],
                conditions["theta0"], conditions["omega0"],
            )
        self.steps = 0
        self.reward = 0.0
        self.end_reason: str | None = None
        self.touchdown_step: int | None = None
        self.touchdown_state: np.ndarray | None = None
        self._contacts: list[tuple[float, float]] = []
        self._last_obs = obs
        return self._observe(obs)

    def steer(self, steering: Steering) -> None:
        """Draw the next episode's dispersion by ``steering`` (``nuisance.DrawFeed``)."""
        self._steering = steering

    def step(self, action: np.ndarray) -> tuple[np.ndarray, bool]:
        ll, env = self._ll, self.env
        if self._feed is not None:
            self._feed.step_bin = self._step_bin(action)
        ll.MAIN_ENGINE_POWER = self._main_power * self._main_gain
        ll.SIDE_ENGINE_POWER = self._side_power * self._side_gain
        try:
            obs, reward, terminated, _, _ = env.step(action if self.continuous else int(action[0]))
        finally:
            ll.MAIN_ENGINE_POWER, ll.SIDE_ENGINE_POWER = self._main_power, self._side_power
        self.steps += 1
        self.reward += float(reward)
        self._last_obs = obs
        self._track_touchdown(obs)
        if terminated:
            if env.game_over:
                self.end_reason = "crash"
            elif abs(float(obs[0])) >= 1.0:
                self.end_reason = "out_of_bounds"
            else:
                self.end_reason = "rest"
        elif self.steps >= MAX_EPISODE_STEPS:
            self.end_reason = "timeout" if self.touchdown_step is not None else "no_touchdown"
        return self._observe(obs), self.end_reason is not None

    def outcome(self) -> EpisodeOutcome:
        record: dict[str, float | None] = dict.fromkeys(
            ("x", "y", "vx", "vz", "theta", "omega", "c_left", "c_right"), None)
        if self.touchdown_state is not None:
            s = self.touchdown_state
            record.update(x=float(s[0]), y=float(s[1]), vx=float(s[2]), vz=float(s[3]),
                          theta=float(s[4]), omega=float(s[5]))
            left, right = self._contact_fractions()
            record.update(c_left=left, c_right=right)
        return EpisodeOutcome(
            record=record,
            reward=self.reward,
            length=self.steps,
            end_reason=self.end_reason or "error",
            extra={"touchdown_step": self.touchdown_step} if self._feed is None else
            {"touchdown_step": self.touchdown_step, NUISANCE_KEY: self.nuisance_record()},
        )

    def nuisance_record(self) -> dict[str, Any] | None:
        """A steered episode's draws so far, per bin (``domains/nuisance.py``); None when not steered.
        The engine records it with a rollout that ended in an error too: its weight is its path's."""
        return None if self._feed is None else self._feed.statistics.to_json(BINS.component, self._feed.moved)

    def partial_record(self) -> dict[str, float]:
        """The outcome quantities already fixed during the episode (for training shaping):
        the kinematic ones from touchdown on, the contact fractions once their window closed."""
        if self.touchdown_state is None:
            return {}
        s = self.touchdown_state
        known = {"x": float(s[0]), "y": float(s[1]), "vx": float(s[2]), "vz": float(s[3]),
                 "theta": float(s[4]), "omega": float(s[5])}
        if len(self._contacts) >= CONTACT_WINDOW:
            known["c_left"], known["c_right"] = self._contact_fractions()
        return known

    def shaping_state(self) -> tuple[dict[str, float], float]:
        """The touchdown quantities as they are now (true state) and a proximity weight in
        [0, 1] that grows as the lander nears the pad, for potential-based training shaping."""
        o = self._last_obs
        values = {"x": float(o[0]), "vx": float(o[2]), "vz": float(o[3]), "theta": float(o[4])}
        return values, 1.0 / (1.0 + 4.0 * max(float(o[1]), 0.0))

    def render(self) -> np.ndarray | None:
        if not self._sparse:
            return self.env.render()
        self.env.render_mode = "rgb_array"
        try:
            return self.env.render()
        finally:
            self.env.render_mode = None

    def render_sparsely(self) -> None:
        """Frames at a few steps only: no exhaust particles. Gymnasium makes them on every engine
        step while a render mode is set, and ages and removes them only as it draws a frame; between
        sparse frames they pile up (hundreds of bodies on the ground in a still, and Box2D's step
        100 times slower). The lander's physics is the same either way: a particle collides with
        the ground only."""
        self._sparse = True
        self.env.render_mode = None

    def close(self) -> None:
        self.env.close()

    # -- internals ----------------------------------------------------------------
    def _step_bin(self, action: np.ndarray) -> int | None:
        """The bin of this step's dispersion: phase (before touchdown, in the contact window, after
        it: none), altitude of the true state, and which engines fire (as Gymnasium decides it)."""
        if self.touchdown_step is None:
            phase: int | None = 0
        else:
            phase = 1 if len(self._contacts) < CONTACT_WINDOW else None
        if self.continuous:
            main, side = bool(action[0] > 0.0), bool(abs(action[1]) > 0.5)
        else:
            main, side = int(action[0]) == 2, int(action[0]) in (1, 3)
        return dispersion_bin(phase, float(self._last_obs[1]), main, side)

    def _observe(self, obs: np.ndarray) -> np.ndarray:
        if self._noise_std > 0.0:
            seen = obs.copy()
            seen[:6] += self._noise_rng.normal(0.0, self._noise_std, size=6).astype(np.float32)
            return seen
        return obs

    def true_contacts(self) -> tuple[bool, bool]:
        """(left, right) leg touching the ground now, from the Box2D contact list.

        legs[0] sits at +x (screen right, obs[6]); legs[1] at −x (obs[7]).
        """
        right_leg, left_leg = self.env.legs
        return (any(ce.contact.touching for ce in left_leg.contacts),
                any(ce.contact.touching for ce in right_leg.contacts))

    def _track_touchdown(self, obs: np.ndarray) -> None:
        if self.touchdown_step is None:
            # Before touchdown the latch is exact: it goes up at the first BeginContact.
            legs = self.env.legs
            if not (legs[0].ground_contact or legs[1].ground_contact):
                return
            left, right = self.true_contacts()
            if not (left or right):
                return
            self.touchdown_step = self.steps
            self.touchdown_state = np.array(obs[:6], dtype=np.float64)
            self._contacts.append((float(left), float(right)))
        elif len(self._contacts) < CONTACT_WINDOW:
            left, right = self.true_contacts()
            self._contacts.append((float(left), float(right)))

    def _contact_fractions(self) -> tuple[float, float]:
        window = list(self._contacts)
        if len(window) < CONTACT_WINDOW:
            if self.end_reason in ("rest", "timeout"):
                last = window[-1] if window else (0.0, 0.0)
            else:  # crash, out of bounds: the lander is no longer standing
                last = (0.0, 0.0)
            window += [last] * (CONTACT_WINDOW - len(window))
        arr = np.asarray(window)
        return float(arr[:, 0].mean()), float(arr[:, 1].mean())

    def _set_initial_state(self, x0: float, y0: float, vx0: float, vz0: float,
                           theta0: float, omega0: float) -> np.ndarray:
        """Rigid-body move of lander and legs to an initial state in normalized obs units.

        Replaces the random push of reset: positions and angle are set exactly, each leg is
        rotated about the lander's centre by the change of angle, velocities are v + ω × r,
        the bodies are woken, and the observation and reward-shaping baseline recomputed.
        """
        env = self.env
        lander = env.lander
        cx = self._half_w + float(x0) * self._half_w
        cy = env.helipad_y + self._leg_down + float(y0) * self._half_h
        vx = float(vx0) * self._fps / self._half_w
        vy = float(vz0) * self._fps / self._half_h
        w = float(omega0) * self._fps / 20.0
        dtheta = float(theta0) - lander.angle
        c, s = math.cos(dtheta), math.sin(dtheta)
        old = lander.position
        for leg in env.legs:
            rx, ry = leg.position[0] - old[0], leg.position[1] - old[1]
            rx, ry = c * rx - s * ry, s * rx + c * ry
            leg.position = (cx + rx, cy + ry)
            leg.angle = leg.angle + dtheta
            leg.linearVelocity = (vx - w * ry, vy + w * rx)
            leg.angularVelocity = w
            leg.awake = True
            leg.ground_contact = False
        lander.position = (cx, cy)
        lander.angle = float(theta0)
        lander.linearVelocity = (vx, vy)
        lander.angularVelocity = w
        lander.awake = True
        pos, vel = lander.position, lander.linearVelocity
        state = np.array([
            (pos.x - self._half_w) / self._half_w,
            (pos.y - (env.helipad_y + self._leg_down)) / self._half_h,
            vel.x * self._half_w / self._fps,
            vel.y * self._half_h / self._fps,
            lander.angle,
            20.0 * lander.angularVelocity / self._fps,
            0.0,
            0.0,
        ], dtype=np.float32)
        env.prev_shaping = (
            -100 * np.sqrt(state[0] ** 2 + state[1] ** 2)
            - 100 * np.sqrt(state[2] ** 2 + state[3] ** 2)
            - 100 * abs(state[4])
        )
        return state
