"""Running whole rollouts in one process: a batch of environment slots, one controller call per step.

A worker owns ``batch_size`` simulator slots. Each slot runs one rollout at a time; when
it finishes, the slot takes the next index of the worker's queue. Every step, the
observations of all running slots go to the controller in one batched call. Nothing
crosses a process boundary per step.

Faults never drop a rollout: an exception from the environment or the controller, a
NaN/inf observation, or a NaN/inf or wrongly shaped action ends that rollout with end
reason ``error`` (and the message), and the other slots go on.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sized
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from clearance.conditions import ConditionDistribution
from clearance.domains.base import ERROR, Domain, EpisodeOutcome, action_space_of, end_reason_problem
from clearance.domains.nuisance import NUISANCE_KEY, Steering
from clearance.errors import DomainError, expected
from clearance.evidence.records import RolloutResult
from clearance.policies.base import Controller, is_stateful
from clearance.policies.isolation import ControllerRef
from clearance.policies.isolation.calls import call_batch, check_space, describe_exception
from clearance.policies.isolation.process import ControllerProcess
from clearance.rollout.seeds import RolloutSeeds, rollout_seeds, scenario_seed, tree_env_seed
from clearance.safety import SafetySpec


@dataclass
class RolloutTask:
    """Everything a worker needs to compute any rollout index of a campaign."""

    domain: Domain
    #: The controller, or a ref to user code that each worker loads itself.
    controller: Controller | ControllerRef
    conditions: ConditionDistribution
    spec: SafetySpec
    master_seed: int
    batch_size: int = 16
    #: Operating conditions chosen for these indices by a search (``clearance falsify`` /
    #: ``estimate``) instead of drawn from ``conditions``; the nuisance streams (reset seed,
    #: sensor noise, the controller's own) still come from the seed tree, so each such rollout
    #: is a pure function of (its ζ, the master seed, its index).
    points: Mapping[int, Mapping[str, Any]] | None = None
    #: For a sensitivity design: the index whose nuisance streams a rollout reuses (common
    #: random numbers, so two rows that differ in one parameter differ in nothing else).
    nuisance: Mapping[int, int] | None = None
    #: A campaign allocating rollouts to regimes: the mixture component each of these indices
    #: draws its ζ from (``Mixture.sample_in``), chosen from the rows before it.
    components: Mapping[int, int] | None = None
    #: A sequential importance sampler's rollouts: how each of these indices draws its movable
    #: per-step nuisance (``domains/nuisance.py``): each moved draw is a transform of its own value.
    steering: Mapping[int, Steering] | None = None

    def seed_index(self, index: int) -> int:
        """The seed-tree index of rollout ``index``'s nuisance streams (itself, but in a design)."""
        return index if self.nuisance is None else self.nuisance.get(index, index)

    def seeds_of(self, index: int) -> RolloutSeeds:
        """Rollout ``index``'s streams: the seed tree's, with its scenario's reset seed where its
        conditions name one (``rollout.seeds.scenario_seed``)."""
        seeds = rollout_seeds(self.master_seed, self.seed_index(index))
        own = scenario_seed(self.conditions, index) if self.nuisance is None else None
        return seeds if own is None else replace(seeds, env_seed=own)

    def env_seed_of(self, index: int) -> int:
        """Rollout ``index``'s reset seed, as ``seeds_of(index).env_seed`` gives it, without the
        other streams (what a result's seed is checked against)."""
        own = scenario_seed(self.conditions, index) if self.nuisance is None else None
        return tree_env_seed(self.master_seed, self.seed_index(index)) if own is None else own

    def conditions_of(self, index: int, seeds: RolloutSeeds) -> dict[str, Any]:
        if self.components is not None and index in self.components:
            return self.conditions.sample_in(self.components[index], seeds.condition_rng)  # type: ignore[attr-defined]
        if self.points is None:
            sample_at = getattr(self.conditions, "sample_at", None)  # a mixture's: by the rollout's index too
            return sample_at(index, seeds.condition_rng) if sample_at else self.conditions.sample(seeds.condition_rng)
        if index not in self.points:
            raise DomainError(expected("operating conditions for every rollout a search runs",
                                       f"none for rollout {index}"))
        return dict(self.points[index])


class _Slot:
    __slots__ = ("sim", "id", "index", "seeds", "conditions", "t0", "obs")
    seeds: RolloutSeeds
    conditions: dict[str, Any]
    t0: float
    obs: np.ndarray

    def __init__(self, sim: Any, slot_id: int) -> None:
        self.sim = sim
        self.id = slot_id  # fixed for the slot's life: a stateful controller keys its state by it
        self.index = -1


def _steer(task: RolloutTask, slot: _Slot, steering: Steering) -> None:
    steer = getattr(slot.sim, "steer", None)
    if not callable(steer):
        raise DomainError(expected("a domain whose simulator can move its per-step nuisance (steer), for a "
                                   "sequential importance sampler", task.domain.name))
    steer(steering)


def _error_result(task: RolloutTask, slot: _Slot, message: str) -> RolloutResult:
    sim = slot.sim
    flags = {c.name: False for c in task.spec.constraints}
    return RolloutResult(
        index=slot.index,
        seed=slot.seeds.env_seed,
        conditions=slot.conditions,
        record=dict.fromkeys(task.domain.outcome_quantities),
        flags=flags,
        safe=False,
        reward=float(getattr(sim, "reward", 0.0) or 0.0),
        length=int(getattr(sim, "steps", 0) or 0),
        end_reason=ERROR,
        wall_seconds=time.perf_counter() - slot.t0,
        error=message,
        extra=_nuisance_so_far(task, slot),
    )


def _nuisance_so_far(task: RolloutTask, slot: _Slot) -> dict[str, Any]:
    """A steered rollout that ended in an error: its draws so far (its weight is that path's)."""
    if task.steering is None or slot.index not in task.steering:
        return {}
    record = getattr(slot.sim, "nuisance_record", None)
    try:
        got = record() if callable(record) else None
    except Exception:  # the simulator is what failed: the row is weighted as drawn from G
        got = None
    return {} if got is None else {NUISANCE_KEY: got}


def _outcome(task: RolloutTask, slot: _Slot) -> EpisodeOutcome:
    """The finished episode's outcome, checked: anything malformed is the domain's error."""
    name = task.domain.name
    try:
        out = slot.sim.outcome()
    except Exception as exc:
        raise DomainError(expected(f"the {name} domain's outcome() to return the episode's outcome",
                                   describe_exception(exc))) from None
    if not isinstance(out, EpisodeOutcome) or not isinstance(out.record, dict):
        raise DomainError(expected(f"the {name} domain's outcome() to return an EpisodeOutcome with a dict record",
                                   type(out).__name__))
    bad = next((k for k, v in out.record.items() if not (v is None or isinstance(v, (int, float, np.number)))), None)
    if bad is not None:
        raise DomainError(expected(f"numbers (or None) in the {name} domain's outcome record",
                                   f"{bad} = {out.record[bad]!r}"))
    if isinstance(out.reward, bool) or not isinstance(out.reward, (int, float, np.number)) or not np.isfinite(out.reward):
        raise DomainError(expected(f"a finite reward from the {name} domain", out.reward))
    if isinstance(out.length, bool) or not isinstance(out.length, (int, np.integer)) or out.length < 0:
        raise DomainError(expected(f"an episode length (int ≥ 0) from the {name} domain", out.length))
    if (problem := end_reason_problem(task.domain, out.end_reason)) is not None:
        raise DomainError(expected(f"{problem} from the {name} domain", out.end_reason))
    return out


def _bad_shape(task: RolloutTask, obs: Any) -> DomainError:
    return DomainError(expected(f"observations of shape ({task.domain.observation_dim},) from the "
                                f"{task.domain.name} domain", f"shape {np.shape(obs)}"))


def _finished_result(task: RolloutTask, slot: _Slot) -> RolloutResult:
    out = _outcome(task, slot)
    flags, safe = task.spec.evaluate(out.record)
    return RolloutResult(
        index=slot.index,
        seed=slot.seeds.env_seed,
        conditions=slot.conditions,
        record=out.record,
        flags=flags,
        safe=bool(safe),
        reward=float(out.reward),
        length=int(out.length),
        end_reason=out.end_reason,
        wall_seconds=time.perf_counter() - slot.t0,
        extra=out.extra,
    )


#: What a lazy index stream yields when no index is there yet (a worker whose deciding process
#: hands out indices as the evidence needs them): the slot waits, the others keep stepping.
PENDING = -1


def simulate(task: RolloutTask, indices: Iterable[int], should_stop: Callable[[], bool] = lambda: False,
             simulators: list[Any] | None = None) -> Iterator[RolloutResult]:
    """Run rollouts ``indices`` with up to ``task.batch_size`` concurrent slots; yield each as it ends.

    ``indices`` may be a lazy iterator (a worker pulling chunks): a slot asks for the next
    index only when it is free, and one that gets ``PENDING`` stays idle (asked again after the
    next step) while the other slots step on. ``simulators`` lets a caller reuse environment slots.
    """
    n_slots = min(task.batch_size, len(indices)) if isinstance(indices, Sized) else task.batch_size
    if n_slots == 0:
        return
    sims = simulators if simulators is not None else []
    while len(sims) < n_slots:
        sims.append(task.domain.make_simulator())
    slots = [_Slot(s, k) for k, s in enumerate(sims[:n_slots])]
    run = _Batch(task, iter(indices))
    active = [s for s in slots if run.start(s)]
    yield from run.drain()
    batch = np.empty((len(slots), task.domain.observation_dim), dtype=np.float32)
    while active or (run.idle and not run.exhausted):
        if should_stop():
            return
        if run.idle and not run.exhausted:
            active += run.restart_idle()
            yield from run.drain()
        if not active:
            time.sleep(0.0005)  # every slot waits for an index: the deciding process releases them
            continue
        screened = run.screen(active, batch)
        active = run.step(active, batch) if screened is None else screened
        yield from run.drain()


#: This worker's controller processes, one per (ref, domain sizes, batch size): kept across
#: ``simulate`` calls (a Ray worker runs one per chunk) so a model is loaded once per worker.
_PROCESSES: dict[tuple[ControllerRef, int, int, int], ControllerProcess] = {}


def controller_process(ref: ControllerRef, domain: Domain, batch_size: int) -> ControllerProcess:
    key = (ref, domain.observation_dim, domain.action_dim, batch_size)
    if key not in _PROCESSES:
        _PROCESSES[key] = ControllerProcess(ref, domain, batch_size)
    return _PROCESSES[key]


def close_controller_processes() -> None:
    """End this worker's controller processes and whatever each left running (its process
    group): a worker calls it before it exits, which ``os._exit`` would otherwise skip."""
    while _PROCESSES:
        _, process = _PROCESSES.popitem()
        process.close()


class _Batch:
    """The rollouts of one ``simulate`` call: the queue of indices, the controller (user code:
    the handle on its own process, never loaded here) and the results not yet yielded."""

    def __init__(self, task: RolloutTask, queue: Iterator[int]) -> None:
        self.task, self.queue = task, queue
        self.obs_dim, self.act_dim = task.domain.observation_dim, task.domain.action_dim
        self.remote = (controller_process(task.controller, task.domain, task.batch_size)
                       if isinstance(task.controller, ControllerRef) else None)
        self.controller: Any = task.controller
        self.stateful = self.remote is None and is_stateful(self.controller)
        space = action_space_of(task.domain)
        self.choices = space.n if space is not None and space.kind == "discrete" else 0
        self.out: list[RolloutResult] = []
        #: Slots without a rollout because no index was there yet (PENDING), and whether the stream ended.
        self.idle: list[_Slot] = []
        self.exhausted = False

    def drain(self) -> list[RolloutResult]:
        out, self.out = self.out, []
        return out

    def start(self, slot: _Slot) -> bool:
        """Start the next queued rollout in ``slot``; False when the queue is empty."""
        task = self.task
        while (index := next(self.queue, None)) is not None:
            if index == PENDING:
                slot.index = -1
                self.idle.append(slot)
                return False
            slot.index = index
            slot.t0 = time.perf_counter()
            slot.seeds = task.seeds_of(index)
            slot.conditions = task.conditions_of(index, slot.seeds)
            if task.steering is not None and index in task.steering:
                _steer(task, slot, task.steering[index])
            try:
                obs = slot.sim.start(slot.conditions, slot.seeds.env_seed, slot.seeds.noise_rng)
                obs = np.asarray(obs, dtype=np.float32)
            except DomainError:  # the domain broke its protocol: its error, not this rollout's
                raise
            except Exception as exc:  # the rollout is recorded, never dropped
                self.out.append(_error_result(task, slot, describe_exception(exc)))
                continue
            if obs.shape != (self.obs_dim,):
                raise _bad_shape(task, obs)
            if not np.all(np.isfinite(obs)):  # a physical failure, recorded like any other
                self.out.append(_error_result(task, slot, f"environment returned a NaN/inf observation {obs.tolist()}"))
                continue
            slot.obs = obs
            if self.remote is not None:
                error = self.remote.begin(slot.id, slot.seeds.controller_rng)
                if error is None:
                    return True
                self.out.append(_error_result(task, slot, error))
                continue
            try:
                if self.stateful:
                    self.controller.reset([slot.id])
                return True
            except Exception as exc:
                self.out.append(_error_result(task, slot, "controller reset raised " + describe_exception(exc)))
        slot.index = -1
        self.exhausted = True
        return False

    def restart_idle(self) -> list[_Slot]:
        """Start what can be started in the idle slots now; the ones still waiting stay idle."""
        waiting, self.idle = self.idle, []
        started = []
        for k, slot in enumerate(waiting):
            if self.start(slot):
                started.append(slot)
            elif not self.exhausted and slot in self.idle:  # PENDING: the rest wait too, not asked again now
                self.idle.extend(waiting[k + 1:])
                break
        return started

    def screen(self, active: list[_Slot], batch: np.ndarray) -> list[_Slot] | None:
        """Gather the observations into ``batch``; check them for the whole batch at once (one
        isfinite per step, not one per environment). None when all are good, else the slots
        left after ending the rollouts whose observation is bad."""
        for j, slot in enumerate(active):
            # Checked, not assigned blindly: numpy would broadcast a scalar into the whole row.
            if np.shape(slot.obs) != (self.obs_dim,):
                raise _bad_shape(self.task, slot.obs)
            try:
                batch[j] = slot.obs
            except (TypeError, ValueError):
                raise _bad_shape(self.task, slot.obs) from None
        finite = np.asarray(np.isfinite(batch[:len(active)]).all(axis=1))
        if finite.all():
            return None
        keep = []
        for j, slot in enumerate(active):
            if not finite[j]:
                self.out.append(_error_result(self.task, slot, "environment returned a NaN/inf observation"))
                if self.start(slot):
                    keep.append(slot)
            else:
                keep.append(slot)
        return keep

    def step(self, active: list[_Slot], batch: np.ndarray) -> list[_Slot]:
        """One controller call for the batch and one environment step per slot; the slots
        still running (a finished slot starts the next queued rollout)."""
        if self.remote is not None:
            actions, failures = self.remote.act(batch[:len(active)], [slot.id for slot in active])
        else:
            gens = [slot.seeds.controller_rng for slot in active]
            ids = [slot.id for slot in active] if self.stateful else None
            actions, failures = call_batch(self.controller, batch[:len(active)], gens, self.act_dim, ids)
        if self.choices:
            check_space(self.choices, actions, failures)
        still: list[_Slot] = []
        for j, slot in enumerate(active):
            failure = failures.get(j)
            done = False
            if failure is None:
                try:
                    slot.obs, done = slot.sim.step(actions[j])
                except DomainError:
                    raise
                except Exception as exc:
                    failure = describe_exception(exc)
            if failure is not None:
                self.out.append(_error_result(self.task, slot, failure))
                done = True
            elif done:
                self.out.append(_finished_result(self.task, slot))
            if not done or self.start(slot):
                still.append(slot)
        return still


def run_inline(task: RolloutTask, indices: Iterable[int]) -> list[RolloutResult]:
    """Convenience: all results of ``indices`` in index order, in this process."""
    return sorted(simulate(task, indices), key=lambda r: r.index)

