"""The operating conditions a ``gym:`` domain sets on the environment itself, one class per kind
of key (``attr.``, ``config.``, ``vehicles.``, ``mujoco.``), registered in :data:`APPLIERS`.

Each kind finds what it may set on a freshly built environment (``discover``: the names and
their defaults, which become the domain's parameter ranges), keeps what each environment of a
slot was built with (``built``), and at every rollout's start restores that, then sets the
rollout's values (``before_reset``; ``after_reset`` for what the reset creates): a reused slot
accumulates nothing, and a slot holding one environment per ``make.*`` value restores each to
its own build. ``make.*`` keys choose which environment (:func:`make_keywords`); the
perturbations of what the controller sees and does are ``perturbations.py``'s.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from clearance.conditions import ParameterRange

MAKE = "make."


def make_keywords(conditions: Mapping[str, Any]) -> dict[str, Any]:
    """The ``gymnasium.make`` keywords of a rollout's conditions (``make.NAME`` → NAME)."""
    return {k[len(MAKE):]: v for k, v in sorted(conditions.items()) if k.startswith(MAKE)}


def numeric(values: Mapping[str, Any], upper: bool = False) -> dict[str, float]:
    """The public numbers (ints, floats, bools; upper-case names only with ``upper``) of a mapping."""
    return {k: float(v) for k, v in values.items() if isinstance(k, str) and not k.startswith("_")
            and (k.isupper() or not upper) and isinstance(v, (int, float, np.number)) and not isinstance(v, np.ndarray)}


def typed(default: Any, value: Any) -> Any:
    """A condition's float in its default's type: a bool is value ≠ 0; where the default is an
    int, a whole value is an int (``lanes_count``) and any other stays a float (highway-env's
    ``vehicles_density`` defaults to the int 1 and means a real number)."""
    if isinstance(default, (bool, np.bool_)):
        return bool(value != 0)
    if isinstance(default, (int, np.integer)):
        return int(value) if float(value).is_integer() else float(value)
    return type(default)(value)


class Applier:
    """One kind of condition key. Subclasses set ``prefix`` and override what they need."""

    prefix: ClassVar[str]
    #: Whether ``discover`` reads the environment after its first reset (what the reset creates).
    after_first_reset: ClassVar[bool] = False

    def discover(self, env: Any) -> dict[str, float]:
        """NAME → default of everything a condition ``prefix + NAME`` may set."""
        raise NotImplementedError

    def ranges(self, found: Mapping[str, float]) -> dict[str, ParameterRange]:
        return {self.prefix + k: ParameterRange(description=self.describe(k, v)) for k, v in found.items()}

    def describe(self, name: str, default: float) -> str:
        raise NotImplementedError

    def built(self, env: Any) -> Any:
        """What the environment holds as built, restored before every rollout (None: nothing)."""
        return None

    def before_reset(self, env: Any, built: Any, values: Mapping[str, float]) -> None:
        """Restore ``built``, then set ``values`` (NAME → the rollout's value)."""

    def after_reset(self, env: Any, values: Mapping[str, float]) -> None:
        """Set what the reset has just created."""


class Attributes(Applier):
    """``attr.NAME``: a numeric attribute of ``env.unwrapped`` (CartPole's ``length``)."""

    prefix = "attr."

    def discover(self, env: Any) -> dict[str, float]:
        return numeric(vars(env.unwrapped))

    def describe(self, name: str, default: float) -> str:
        return f"env.unwrapped.{name} (default {default:g})"

    def built(self, env: Any) -> Any:
        # Every attribute a condition may set, as built (its own type): restored before each rollout.
        settable = numeric(vars(env.unwrapped))
        return {k: v for k, v in vars(env.unwrapped).items() if k in settable}

    def before_reset(self, env: Any, built: Any, values: Mapping[str, float]) -> None:
        for name, default in built.items():
            setattr(env.unwrapped, name, default)
        for name, value in values.items():
            setattr(env.unwrapped, name, typed(built[name], value))


def _config(env: Any) -> dict[str, Any]:
    config = getattr(env.unwrapped, "config", None)
    return dict(config) if isinstance(config, dict) else {}


class Config(Applier):
    """``config.NAME``: a numeric entry of ``env.unwrapped.config``, read at each reset
    (highway-env's ``vehicles_density``, ``lanes_count``)."""

    prefix = "config."
    after_first_reset = True

    def discover(self, env: Any) -> dict[str, float]:
        return numeric(_config(env))

    def describe(self, name: str, default: float) -> str:
        return f"env.unwrapped.config[{name!r}] (default {default:g})"

    def built(self, env: Any) -> Any:
        return _config(env)

    def before_reset(self, env: Any, built: Any, values: Mapping[str, float]) -> None:
        if built:
            env.unwrapped.config.update(built)
        for name, value in values.items():
            env.unwrapped.config[name] = typed(built[name], value)


def other_vehicles(env: Any) -> list[Any]:
    """The vehicles on env.unwrapped.road that the agent does not control (highway-env), else []."""
    road = getattr(env.unwrapped, "road", None)
    ours = {id(v) for v in getattr(env.unwrapped, "controlled_vehicles", ())}
    return [v for v in getattr(road, "vehicles", ()) if id(v) not in ours]


class Vehicles(Applier):
    """``vehicles.NAME``: a behaviour constant of every vehicle the agent does not control
    (highway-env's IDM ``TIME_WANTED``, ``POLITENESS``, …), set on each after the reset that
    creates them (an instance attribute: the class keeps its own)."""

    prefix = "vehicles."
    after_first_reset = True

    def discover(self, env: Any) -> dict[str, float]:
        others = other_vehicles(env)
        if not others:
            return {}
        cls = type(others[0])
        return numeric({k: getattr(cls, k) for k in dir(cls)}, upper=True)

    def describe(self, name: str, default: float) -> str:
        return f"{name} of every other vehicle (default {default:g})"

    def after_reset(self, env: Any, values: Mapping[str, float]) -> None:
        for vehicle in other_vehicles(env) if values else ():
            for name, value in values.items():
                setattr(vehicle, name, typed(getattr(vehicle, name), float(value)))


#: Condition → (the MjModel arrays it scales, what it means): a body's inertia scales with its mass.
MUJOCO = {
    "mujoco.body_mass": (("body_mass", "body_inertia"), "scale of every body's mass (and inertia)"),
    "mujoco.geom_friction": (("geom_friction",), "scale of every geom's friction coefficients"),
    "mujoco.actuator_gear": (("actuator_gear",), "scale of every actuator's gear (its strength)"),
    "mujoco.dof_damping": (("dof_damping",), "scale of every joint's damping"),
    "mujoco.gravity": (("opt.gravity",), "scale of the gravity vector"),
}


def _model_array(model: Any, path: str) -> Any:
    obj = model
    for part in path.split("."):
        obj = getattr(obj, part)
    return obj


class Mujoco(Applier):
    """``mujoco.*``: scales of MuJoCo model arrays (domain randomization), applied in place —
    MuJoCo reads the model's own memory — from the values the model was built with."""

    prefix = "mujoco."

    def discover(self, env: Any) -> dict[str, float]:
        return dict.fromkeys((k[len(self.prefix):] for k in MUJOCO), 1.0) if self.built(env) else {}

    def ranges(self, found: Mapping[str, float]) -> dict[str, ParameterRange]:
        return {k: ParameterRange(0.0, 100.0, open_low=True, description=d) for k, (_, d) in MUJOCO.items()
                } if found else {}

    def built(self, env: Any) -> Any:
        model = getattr(env.unwrapped, "model", None)
        if model is None or not hasattr(model, "body_mass"):
            return {}
        return {path: np.array(_model_array(model, path)) for paths, _ in MUJOCO.values() for path in paths}

    def before_reset(self, env: Any, built: Any, values: Mapping[str, float]) -> None:
        if not built:
            return
        model = env.unwrapped.model
        for name, (paths, _) in MUJOCO.items():
            scale = float(values.get(name[len(self.prefix):], 1.0))
            for path in paths:
                _model_array(model, path)[...] = built[path] * scale


#: Every kind of condition set on the environment, in the order a rollout's start applies them.
APPLIERS: tuple[Applier, ...] = (Attributes(), Config(), Vehicles(), Mujoco())


def values_of(applier: Applier, conditions: Mapping[str, Any]) -> dict[str, float]:
    """NAME → value of a rollout's conditions under ``applier``'s prefix, in the conditions' order."""
    n = len(applier.prefix)
    return {k[n:]: v for k, v in conditions.items() if k.startswith(applier.prefix)}
