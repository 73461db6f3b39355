"""``gymnasium.make`` as a ``gym:`` domain calls it: every failure one line, the time limit's
keyword as the int Gymnasium wants."""

from __future__ import annotations

from typing import Any

from clearance.errors import ConfigError, expected


def make_env(env_id: str, render_mode: str | None = None, **kwargs: Any) -> Any:
    import gymnasium as gym

    if render_mode is not None:  # not every environment takes the keyword
        kwargs = {**kwargs, "render_mode": render_mode}
    steps = kwargs.get("max_episode_steps")
    if isinstance(steps, float) and steps.is_integer():  # gym.make's own keyword wants an int; conditions hold floats
        kwargs["max_episode_steps"] = int(steps)
    try:
        # Without Gymnasium's passive checker: it only warns about a first reset and step the
        # domain checks itself, and then costs a wrapper's call on every step.
        return gym.make(env_id, disable_env_checker=True, **kwargs)
    except Exception as exc:  # noqa: BLE001 - an unknown id, a missing extra, a bad keyword
        raise ConfigError(expected(f"a Gymnasium environment gym.make({env_id!r}{', …' if kwargs else ''}) builds",
                                   f"{exc.__class__.__name__}: {str(exc)[:200]}")) from None
