"""Stills of failed rollouts for the report: each replayed from its seed, the frame of the step
from which its first failed constraints stayed failed (the moment it failed) as a PNG. Made
here, by the pipeline, and handed to the report as images: the report renders, it never
simulates.

Replaying runs the controller in this process, so the report shows stills only for
controllers that run no user code (built-in, exported, SB3 zips read without unpickling);
for a ``module:callable``, ``--trust-model-code`` or ONNX controller it says how to replay
instead.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from clearance.errors import ClearanceError
from clearance.evidence.ledger import Ledger
from clearance.policies.source import runs_user_code
from clearance.replay import replay_rollout


@dataclass(frozen=True)
class Still:
    png: bytes
    caption: str


def failure_stills(ledger_path: str | Path, campaign_id: int | None, count: int) -> dict[int, Still]:
    """index → the still of the moment it failed, for the first ``count`` failed rollouts the
    decision used."""
    if count <= 0:
        return {}
    with Ledger(ledger_path, create=False, readonly=True) as ledger:
        campaign = ledger.campaign(campaign_id)
        if runs_user_code(campaign.controller.get("spec", ""), trust_model_code=False):
            return {}
        failed = [r.index for r in campaign.used(ledger.rollouts(campaign.id)) if not r.safe]
    out: dict[int, Still] = {}
    for index in failed[:count]:
        try:
            rep = replay_rollout(ledger_path, index, campaign.id, every=1000000, at_failure=True)
        except ClearanceError:
            return out  # a controller that no longer matches its hash: the table still lists the failures
        frames = [f for f in rep.frames if f is not None]
        if frames:
            when = rep.failure.caption() if rep.failure is not None else "its last frame"
            out[index] = Still(_png(frames[-1]), f"rollout {index}: {when}")
    return out


def _png(frame: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.asarray(frame, dtype=np.uint8)).save(buf, format="PNG", optimize=True)
    return buf.getvalue()
