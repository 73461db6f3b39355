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
from clearance.domains.base import EpisodeOutcome
from clearance.domains.probed import is_probed
from clearance.errors import InvalidInputError, expected
from clearance.evidence.ledger import Ledger
from clearance.evidence.records import RolloutResult
from clearance.policies.loader import check_recorded_code, load_recorded_controller
from clearance.rollout.engine import RolloutTask, simulate
from clearance.rollout.recorded import recorded_task


@dataclass
class Replay:
    recorded: RolloutResult
    replayed: RolloutResult
    frames: list[np.ndarray]
    mismatches: list[str]

    @property
    def matches(self) -> bool:
        return not self.mismatches


class _RecordingSimulator:
    """Wraps a simulator built with render_mode="rgb_array" and keeps a frame every ``every`` steps."""

    def __init__(self, sim: Any, every: int) -> None:
        self.sim, self.every = sim, every
        self.frames: list[Any] = []

    def _frame(self) -> None:
        render = getattr(self.sim, "render", None)  # optional in the simulator protocol
        if render is not None:
            frame = render()
            if frame is not None:
                self.frames.append(frame)

    def start(self, conditions: dict[str, float], env_seed: int, noise_rng: np.random.Generator) -> np.ndarray:
        obs = self.sim.start(conditions, env_seed, noise_rng)
        self._steps = 0
        self._frame()
        return obs

    def step(self, action: np.ndarray) -> tuple[np.ndarray, bool]:
        obs, done = self.sim.step(action)
        self._steps += 1
        if done or self._steps % self.every == 0:
            self._frame()
        return obs, done

    def outcome(self) -> EpisodeOutcome:
        return self.sim.outcome()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.sim, name)


def replay_rollout(ledger_path: str | Path, index: int, campaign_id: int | None = None, every: int = 2,
                   trust_model_code: bool = False, named: Sequence[str] = (), trust_ledger_code: bool = False) -> Replay:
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
        replayed, frames = _replay_in_child(task, index, every)
    else:
        replayed, frames = _replay_here(task, index, every)
    mismatches = []
    for field in ("seed", "safe", "length", "end_reason", "flags", "conditions"):
        a, b = getattr(recorded, field), getattr(replayed, field)
        if a != b:
            mismatches.append(f"{field}: recorded {a!r}, replayed {b!r}")
    # Evidence is bitwise reproducible (DESIGN, Trust): compare exactly, no tolerance.
    if recorded.reward != replayed.reward:
        mismatches.append(f"reward: recorded {recorded.reward!r}, replayed {replayed.reward!r}")
    for k, v in recorded.record.items():
        w = replayed.record.get(k)
        if v != w:
            mismatches.append(f"record {k}: recorded {v!r}, replayed {w!r}")
    return Replay(recorded, replayed, frames, mismatches)


def _replay_here(task: RolloutTask, index: int, every: int) -> tuple[RolloutResult, list[np.ndarray]]:
    sim = _RecordingSimulator(task.domain.make_simulator(render_mode="rgb_array"), max(1, every))
    (replayed,) = list(simulate(task, [index], simulators=[sim]))
    close = getattr(sim.sim, "close", None)
    if close is not None:
        close()
    return replayed, sim.frames


def _replay_child(task: RolloutTask, index: int, every: int, frames_path: str) -> dict[str, Any]:
    replayed, frames = _replay_here(task, index, every)
    if frames:
        np.save(frames_path, np.stack([np.asarray(f, dtype=np.uint8) for f in frames]))
    return asdict(replayed)


def _replay_in_child(task: RolloutTask, index: int, every: int) -> tuple[RolloutResult, list[np.ndarray]]:
    """The rollout re-run in a forked child: its result comes back as JSON, its frames as a
    ``.npy`` read without unpickling — nothing the domain's code wrote is executed here."""
    import tempfile

    from clearance._child import run_in_child

    with tempfile.TemporaryDirectory(prefix="clearance-replay-") as tmp:
        path = str(Path(tmp) / "frames.npy")
        data = run_in_child(_replay_child, task, index, every, path, what=f"the replay of rollout {index}",
                            timeout=600.0, error_class=InvalidInputError, writable=(tmp,))
        try:
            replayed = RolloutResult(**data)
        except TypeError:
            raise InvalidInputError(expected("a replayed rollout record", type(data).__name__)) from None
        frames = list(np.load(path, allow_pickle=False)) if Path(path).is_file() else []
    return replayed, frames


def save_gif(frames: list[np.ndarray], out: str | Path, fps: int = 25) -> Path:
    from PIL import Image

    out = Path(out)
    images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames if f is not None]
    if not images:
        raise InvalidInputError(expected("a domain whose simulator renders frames (render()) for an animation",
                                         "no frames"))
    images[0].save(out, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0, optimize=True)
    return out
