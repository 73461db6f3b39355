"""``--domain gym:ENV_ID``: any registered Gymnasium environment, with no code.

**Nominal is Gymnasium's own episode**: rollout i is ``env.reset(seed=<its recorded env seed>)``
followed by the controller's actions, so a plain Gymnasium loop with the same policy and seed
gives the same return (``env.step`` is the same binary), and anyone can re-run a row.

**Episode quantities** a spec may name, for every environment: ``return``, ``length``,
``terminated``, ``truncated`` (1 or 0), ``last_reward`` (the final step's reward: what tells
a BipedalWalker's fall, −100, from its finish — both terminate); per observation component i
(the observation flattened): ``obs.i.max_abs``, ``obs.i.min``, ``obs.i.max``, ``obs.i.final`` of
the true observations, and ``obs.i.tail_min``, ``obs.i.tail_max``, ``obs.i.tail_max_abs`` over the
last quarter of the episode's steps (a state *held* at the end: Pendulum upright and still); per numeric ``info`` key the first step reports (Safety-Gymnasium's ``cost``,
highway-env's ``crashed``): ``info.KEY.sum``, ``info.KEY.max``, ``info.KEY.final``.

**Dict observations** (goal-conditioned environments: highway-env's ``parking-v0``,
Gymnasium-Robotics' Fetch tasks) are flattened key by key in the space's order, as SB3's
``MultiInputPolicy`` reads them; their components are named by key (``obs.desired_goal.0.final``,
``obs.achieved_goal.1.tail_max_abs``), and ``obs_noise.KEY`` sets the sensor noise of one key
(the others keep ``obs_noise``). Every key must be a ``Box``.

**Image observations** (a 3-D uint8 ``Box``: CarRacing, Atari) have no per-pixel quantities (a
spec judges the episode: ``return``, ``length``, ``info.*``), and two perturbations of what the
controller sees: ``image_noise`` (std, in pixel levels, of Gaussian noise) and
``image_brightness`` (a factor on every pixel), each result clipped to 0 … 255 and rounded to a
pixel level, as a camera delivers it.

**Operating conditions** (a conditions TOML, keys quoted where they hold a dot):

- ``"attr.NAME"``: an attribute of ``env.unwrapped`` set before each reset (CartPole's
  ``length``, ``masspole``, ``force_mag``), restored to its default before the next rollout,
  so a reused slot never accumulates changes; only numeric attributes the environment has;
- ``"config.NAME"``: a numeric entry of ``env.unwrapped.config`` (highway-env's convention:
  ``vehicles_density``, ``vehicles_count``, ``lanes_count``), set before the reset that reads
  it and restored to its default before the next rollout;
- ``"vehicles.NAME"``: a behaviour parameter of every vehicle the agent does not control
  (highway-env's ``road.vehicles``: the IDM's ``TIME_WANTED``, ``DISTANCE_WANTED``,
  ``COMFORT_ACC_MAX``, ``POLITENESS``, …), set on each of them after the reset that creates
  them (vehicles added later in the episode keep their class's values);
- ``"make.NAME"``: a keyword argument of ``gymnasium.make`` (LunarLander's ``gravity``,
  ``enable_wind``), one environment built per distinct value and kept in the slot;
- MuJoCo environments (``pip install 'clearance[mujoco]'``): ``mujoco.body_mass``,
  ``mujoco.geom_friction``, ``mujoco.actuator_gear``, ``mujoco.dof_damping``, ``mujoco.gravity``
  scale those ``MjModel`` arrays (a body's inertia with its mass) at each rollout's start, from
  the values the model was built with, so a reused slot never accumulates them;
- ``obs_noise`` (std of Gaussian noise added to what the controller sees, never to what is
  judged), ``action_gain`` and ``action_bias`` (a ``Box`` action becomes gain·a + bias),
  ``action_delay`` (the action taken k steps earlier is applied; the first k steps apply a zero
  action — 0 for ``Discrete``).

No default spec: what "safe" means is the user's to say (``--spec``); without one the domain
refuses with an example. End reasons are Gymnasium's: ``terminated`` when the environment ended
the episode (a goal reached, a pole fallen, a walker at the end of its course or on its back:
``last_reward`` and ``info.*`` tell them apart), ``truncated`` when its time limit did.

The package: ``domain.py`` (the domain), ``episode.py`` (a slot), ``appliers.py`` (one class
per kind of condition set on the environment), ``perturbations.py`` (what the controller sees
and does), ``make.py`` (``gymnasium.make``).
"""


from __future__ import annotations

from clearance.domains.gym_env.domain import PREFIX, GymDomain, RandomAction, gym_domain
from clearance.domains.gym_env.episode import GymSimulator, info_statistics

__all__ = ["PREFIX", "GymDomain", "GymSimulator", "RandomAction", "gym_domain", "info_statistics"]
