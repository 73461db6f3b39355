"""``clearance monitor``: field outcomes of an approved controller watched by a designed CUSUM
(``stats/monitoring.py``), with a state that survives restarts and a record of its alarms.

The state is a small JSON file beside the ledger (``LEDGER.monitor-ID.json`` unless named): the
campaign it watches (its digest and seal), the design, the statistic, the episodes counted and
every alarm and reset. It is rewritten atomically after every episode (a SIGKILL loses at most
the episode in flight). A state written for another campaign or another design is refused;
``--reset`` re-arms a monitor after an alarm was investigated and is recorded as such.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from clearance.errors import InvalidInputError, LedgerError, expected
from clearance.runs.approved import ApprovedCampaign
from clearance.runs.field import FieldOutcome
from clearance.stats.monitoring import CusumDesign

__all__ = ["Alarm", "MonitorResult", "MonitorState", "default_state_path", "run_monitor"]

#: ζ of the unsafe episodes that drove an alarm, kept with it (the latest ones).
KEPT_ZETAS = 20


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


@dataclass(frozen=True)
class Alarm:
    #: The monitor's episode count at the alarm (the alarm's own episode included).
    episode: int
    at: str
    statistic: int
    #: Episodes since the statistic last stood at 0, and the unsafe ones among them.
    run: int
    unsafe_in_run: int
    zetas: list[dict[str, float | bool | str]] = field(default_factory=list)


@dataclass
class MonitorState:
    campaign: str
    campaign_digest: str
    seal: str
    design: dict[str, Any]
    statistic: int = 0
    episodes: int = 0
    unsafe: int = 0
    last_episode_id: int | None = None
    run: int = 0
    unsafe_in_run: int = 0
    run_zetas: list[dict[str, float | bool | str]] = field(default_factory=list)
    alarms: list[dict[str, Any]] = field(default_factory=list)
    resets: list[dict[str, Any]] = field(default_factory=list)
    in_alarm: bool = False
    created_at: str = field(default_factory=_now)

    def save(self, path: Path) -> None:
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            tmp.write_text(json.dumps(asdict(self), indent=1, sort_keys=True) + "\n")
            os.replace(tmp, path)
        except OSError as exc:
            raise InvalidInputError(expected("a writable place for the monitor's state (--state names one)",
                                             f"{path} ({exc.strerror})")) from None

    @classmethod
    def load(cls, path: Path) -> MonitorState:
        try:
            data = json.loads(path.read_text())
            return cls(**data)
        except (OSError, ValueError, TypeError, RecursionError) as exc:
            raise InvalidInputError(expected("a monitor state file written by clearance monitor",
                                             f"{path} ({exc.__class__.__name__})")) from None


@dataclass(frozen=True)
class MonitorResult:
    state_path: Path
    design: CusumDesign
    #: Episodes read this time, and counted in all (across restarts).
    read: int
    skipped: int
    episodes: int
    unsafe: int
    statistic: int
    alarm: Alarm | None
    #: The monitor was already in alarm when this run started (nothing was read).
    was_in_alarm: bool = False

    def to_json(self) -> dict[str, Any]:
        return {"state": str(self.state_path), "design": self.design.describe(), "read": self.read,
                "skipped": self.skipped, "episodes": self.episodes, "unsafe": self.unsafe,
                "statistic": self.statistic, "alarm": asdict(self.alarm) if self.alarm else None,
                "was_in_alarm": self.was_in_alarm}


def default_state_path(approved: ApprovedCampaign) -> Path:
    return approved.ledger.with_name(f"{approved.ledger.name}.monitor-{approved.campaign.id}.json")


def _open_state(approved: ApprovedCampaign, design: CusumDesign, path: Path, reset: bool) -> MonitorState:
    fresh = MonitorState(approved.ref, approved.campaign_digest, approved.seal, design.describe())
    if not path.exists():
        return fresh
    state = MonitorState.load(path)
    if state.campaign_digest != approved.campaign_digest:
        raise LedgerError(expected(f"a monitor state for campaign {approved.ref}", f"{path}, written for {state.campaign}"))
    if state.design != design.describe() and not reset:
        raise InvalidInputError(expected(f"the design its state {path} was written with ({state.design})",
                                         f"{design.describe()} (pass --reset to start the new design afresh)"))
    if reset:
        state.resets.append({"episode": state.episodes, "at": _now(), "was_in_alarm": state.in_alarm,
                             "design": design.describe()})
        state.design, state.in_alarm = design.describe(), False
        state.statistic, state.run, state.unsafe_in_run, state.run_zetas = 0, 0, 0, []
    return state


def _count(state: MonitorState, design: CusumDesign, outcome: FieldOutcome) -> Alarm | None:
    state.statistic = design.step(state.statistic, outcome.safe)
    state.episodes += 1
    state.unsafe += not outcome.safe
    if outcome.episode is not None:
        state.last_episode_id = outcome.episode
    if state.statistic == 0:
        state.run, state.unsafe_in_run, state.run_zetas = 0, 0, []
        return None
    state.run += 1
    if not outcome.safe:
        state.unsafe_in_run += 1
        if outcome.zeta:
            state.run_zetas = [*state.run_zetas, outcome.zeta][-KEPT_ZETAS:]
    if state.statistic < design.threshold:
        return None
    alarm = Alarm(state.episodes, _now(), state.statistic, state.run, state.unsafe_in_run, list(state.run_zetas))
    state.alarms.append(asdict(alarm))
    state.in_alarm = True
    return alarm


def run_monitor(approved: ApprovedCampaign, design: CusumDesign, outcomes: Iterable[FieldOutcome], *,
                state_path: Path | None = None, reset: bool = False) -> MonitorResult:
    """Count field outcomes until the input ends or the alarm is raised (the first alarm ends the
    run: what follows it is not read). Episodes whose id is not above the last one counted are
    skipped, so a source replayed after a restart is not counted twice."""
    path = state_path or default_state_path(approved)
    state = _open_state(approved, design, path, reset)
    read = skipped = 0
    alarm: Alarm | None = None
    if state.in_alarm:
        last = state.alarms[-1] if state.alarms else {}
        return MonitorResult(path, design, 0, 0, state.episodes, state.unsafe, state.statistic,
                             Alarm(**last) if last else None, was_in_alarm=True)
    state.save(path)
    try:
        for outcome in outcomes:
            read += 1
            if outcome.episode is not None and state.last_episode_id is not None \
                    and outcome.episode <= state.last_episode_id:
                skipped += 1
                continue
            alarm = _count(state, design, outcome)
            state.save(path)
            if alarm is not None:
                break
    finally:
        state.save(path)
    return MonitorResult(path, design, read, skipped, state.episodes, state.unsafe, state.statistic, alarm)
