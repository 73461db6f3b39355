"""Replaying one rollout of a ledger from its seed, with frames (Gymnasium's rgb_array render).

Rollout i is a pure function of (controller, spec, distribution, master seed, i), so the
replay must reproduce the recorded outcome exactly; it is compared field by field and a
mismatch is reported (a changed controller file is refused before anything runs).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from clearance.domains import get_domain
from clearance.domains.base import EpisodeOutcome, renamed_end_reason
from clearance.domains.probed import is_probed
from clearance.errors import InvalidInputError, expected
from clearance.evidence.ledger import Ledger
from clearance.evidence.records import RolloutResult
from clearance.policies.loader import check_recorded_code, load_recorded_controller
from clearance.rollout.engine import RolloutTask, simulate
from clearance.rollout.recorded import recorded_task
from clearance.safety import SafetySpec


@dataclass(frozen=True)
class FailureMoment:
    """The step from which a rollout's first failed constraints stayed failed to its end."""

    step: int
    constraints: tuple[str, ...]

    def caption(self) -> str:
        return f"step {self.step}, where {', '.join(self.constraints)} failed for good"


@dataclass
class Replay:
    recorded: RolloutResult
    replayed: RolloutResult
    frames: list[np.ndarray]
    mismatches: list[str]
    #: With ``at_failure``: when it failed (its one frame is of that step); None if it did not.
    failure: FailureMoment | None = None

    @property
    def matches(self) -> bool:
        return not self.mismatches


class _RecordingSimulator:
    """Wraps a simulator built with render_mode="rgb_array" and keeps a frame every ``every`` steps.

    With ``watch`` (a spec), it keeps one frame instead: of the step at which a constraint that
    fails at the end *crossed* its bound — held at every step before it, failed at every step
    from it on, the spec evaluated on the outcome as if the episode ended there. A running
    quantity (``obs.2.max_abs``, the pole's largest angle so far) crosses at the step it first
    exceeds its bound; a quantity of the final state (the lander's touchdown speed, its leg
    contacts) fails or holds by turns, or from the start, and crosses nowhere: its still is the
    last frame."""

    def __init__(self, sim: Any, every: int, watch: SafetySpec | None = None) -> None:
        self.sim, self.every, self.watch = sim, every, watch
        # A still, or frames further apart than an animation's: a simulator whose drawing ages what
        # it draws (LunarLander's exhaust) leaves that out (``render_sparsely``, optional).
        sparsely = getattr(sim, "render_sparsely", None)
        if (watch is not None or every > 2) and sparsely is not None:
            sparsely()
        self.frames: list[Any] = []
        self.failure: FailureMoment | None = None
        #: Per constraint: None while it has held at every step, (step, frame) once it crossed,
        #: False when it failed before it ever held or held again after failing (no crossing).
        self._crossed: dict[str, tuple[int, Any] | None | bool] = {}

    def _render(self) -> Any:
        render = getattr(self.sim, "render", None)  # optional in the simulator protocol
        return render() if render is not None else None

    def _frame(self) -> None:
        frame = self._render()
        if frame is not None:
            self.frames.append(frame)

    def _check(self, done: bool) -> None:
        try:
            flags, _ = self.watch.evaluate(self.sim.outcome().record)  # type: ignore[union-attr]
        except Exception:  # noqa: BLE001 - an outcome not defined mid-episode: the last frame, then
            self.watch = None
            self._frame()
            return
        for name, ok in flags.items():
            state = self._crossed.get(name)
            if state is None and not ok:  # held until now: it crosses here (at the start: never held)
                self._crossed[name] = (self._steps, self._render()) if self._steps > 0 and name in self._crossed \
                    else False
            elif isinstance(state, tuple) and ok:  # held again: not a crossing
                self._crossed[name] = False
            elif name not in self._crossed:
                self._crossed[name] = None
        if not done:
            return
        crossings = {n: v for n, v in self._crossed.items() if isinstance(v, tuple) and not flags.get(n, True)}
        if crossings:
            step = min(v[0] for v in crossings.values())
            names = tuple(n for n, v in crossings.items() if v[0] == step)
            self.failure = FailureMoment(step, names)
            self.frames = [f for f in (crossings[names[0]][1],) if f is not None]
        else:
            self._frame()

    def start(self, conditions: dict[str, float], env_seed: int, noise_rng: np.random.Generator) -> np.ndarray:
        obs = self.sim.start(conditions, env_seed, noise_rng)
        self._steps = 0
        if self.watch is None:
            self._frame()
        else:
            self._check(done=False)
        return obs

    def step(self, action: np.ndarray) -> tuple[np.ndarray, bool]:
        obs, done = self.sim.step(action)
        self._steps += 1
        if self.watch is not None:
            self._check(done)
        elif done or self._steps % self.every == 0:
            self._frame()
        return obs, done

    def outcome(self) -> EpisodeOutcome:
        return self.sim.outcome()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.sim, name)


def replay_rollout(ledger_path: str | Path, index: int, campaign_id: int | None = None, every: int = 2,
                   trust_model_code: bool = False, named: Sequence[str] = (), trust_ledger_code: bool = False,
                   at_failure: bool = False) -> Replay:
    """Re-run rollout ``index`` from its seed and compare it with its row; frames every ``every``
    steps, or (``at_failure``) one frame, of the moment it failed (``Replay.failure``)."""
    with Ledger(ledger_path, create=False, readonly=True) as ledger:
        campaign = ledger.campaign(campaign_id)
        recorded = next((r for r in ledger.rollouts(campaign.id) if r.index == index), None)
        if recorded is None:
            indices = sorted(ledger.indices(campaign.id))
            span = f"0…{indices[-1]}" if indices else "none"
            raise InvalidInputError(expected(f"a rollout index of campaign {campaign.id} ({span})", index))
    check_recorded_code(campaign.domain, campaign.controller, named, trust_ledger_code, trust_model_code)
    domain = get_domain(campaign.domain)
    controller = load_recorded_controller(campaign.controller, domain, trust_model_code=trust_model_code)
    task = recorded_task(campaign, domain, controller.controller, [recorded], batch_size=1)
    if is_probed(domain):  # a plug-in domain's simulator runs in a child, as in a worker
        replayed, frames, failure = _replay_in_child(task, index, every, at_failure)
    else:
        replayed, frames, failure = _replay_here(task, index, every, at_failure)
    mismatches = []
    for field in ("seed", "safe", "length", "end_reason", "flags", "conditions"):
        a, b = getattr(recorded, field), getattr(replayed, field)
        if field == "end_reason":  # a row recorded before the domain renamed it
            a = renamed_end_reason(domain, a)
        if a != b:
            mismatches.append(f"{field}: recorded {a!r}, replayed {b!r}")
    # Evidence is bitwise reproducible (DESIGN, Trust): compare exactly, no tolerance.
    if recorded.reward != replayed.reward:
        mismatches.append(f"reward: recorded {recorded.reward!r}, replayed {replayed.reward!r}")
    for k, v in recorded.record.items():
        w = replayed.record.get(k)
        if v != w:
            mismatches.append(f"record {k}: recorded {v!r}, replayed {w!r}")
    return Replay(recorded, replayed, frames, mismatches, failure)


def _replay_here(task: RolloutTask, index: int, every: int, at_failure: bool = False
                 ) -> tuple[RolloutResult, list[np.ndarray], FailureMoment | None]:
    sim = _RecordingSimulator(task.domain.make_simulator(render_mode="rgb_array"), max(1, every),
                              task.spec if at_failure else None)
    (replayed,) = list(simulate(task, [index], simulators=[sim]))
    close = getattr(sim.sim, "close", None)
    if close is not None:
        close()
    return replayed, sim.frames, sim.failure


def _replay_child(task: RolloutTask, index: int, every: int, frames_path: str, at_failure: bool) -> dict[str, Any]:
    replayed, frames, failure = _replay_here(task, index, every, at_failure)
    if frames:
        np.save(frames_path, np.stack([np.asarray(f, dtype=np.uint8) for f in frames]))
    return {"result": asdict(replayed), "failure": None if failure is None else asdict(failure)}


def _replay_in_child(task: RolloutTask, index: int, every: int, at_failure: bool
                     ) -> tuple[RolloutResult, list[np.ndarray], FailureMoment | None]:
    """The rollout re-run in a forked child: its result comes back as JSON, its frames as a
    ``.npy`` read without unpickling — nothing the domain's code wrote is executed here."""
    import tempfile

    from clearance._child import run_in_child

    with tempfile.TemporaryDirectory(prefix="clearance-replay-") as tmp:
        path = str(Path(tmp) / "frames.npy")
        data = run_in_child(_replay_child, task, index, every, path, at_failure, what=f"the replay of rollout {index}",
                            timeout=600.0, error_class=InvalidInputError, writable=(tmp,))
        try:
            replayed = RolloutResult(**data["result"])
            moment = data["failure"]
            failure = None if moment is None else FailureMoment(int(moment["step"]),
                                                                tuple(str(c) for c in moment["constraints"]))
        except (TypeError, KeyError, ValueError):
            raise InvalidInputError(expected("a replayed rollout record", type(data).__name__)) from None
        frames = list(np.load(path, allow_pickle=False)) if Path(path).is_file() else []
    return replayed, frames, failure


def save_gif(frames: list[np.ndarray], out: str | Path, fps: int = 25) -> Path:
    from PIL import Image

    out = Path(out)
    images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames if f is not None]
    if not images:
        raise InvalidInputError(expected("a domain whose simulator renders frames (render()) for an animation",
                                         "no frames"))
    images[0].save(out, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0, optimize=True)
    return out
