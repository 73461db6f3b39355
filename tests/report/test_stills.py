"""A failed rollout's still is the moment it failed (issue 33, item 8): the step at which a
constraint crossed its bound, not the episode's last frame."""

import numpy as np

from clearance.replay import replay_rollout
from clearance.runs.stills import failure_stills
from tests.cli.helpers import run_cli


def _campaign(tmp_path, *argv):
    ledger = tmp_path / "l.sqlite"
    r = run_cli("validate", *argv, "--fixed", "--max-rollouts", "4", "--min-rollouts", "4", "--allow-no-approval",
                "--workers", "1", "--ledger", str(ledger), "-q")
    assert r.returncode in (1, 3), r.stderr
    return ledger


def test_the_still_of_a_pole_that_fell_is_the_step_it_crossed_its_bound(tmp_path):
    ledger = _campaign(tmp_path, "--domain", "cart-pole", "--controller", "random", "--spec", "example:cartpole",
                       "--conditions", "nominal")
    rep = replay_rollout(ledger, 0, at_failure=True)
    assert rep.matches and not rep.recorded.safe
    # The pole's largest angle so far crosses 0.2 rad before the episode ends (Gymnasium ends it at
    # 0.2095); "whole episode" fails from the start (not truncated yet) and crosses nowhere.
    assert rep.failure is not None and rep.failure.constraints == ("pole",)
    assert 0 < rep.failure.step <= rep.recorded.length and len(rep.frames) == 1
    every = replay_rollout(ledger, 0, every=1)
    assert np.array_equal(rep.frames[0], every.frames[rep.failure.step])  # the frame of that very step
    stills = failure_stills(ledger, None, 1)
    assert stills[0].caption == f"rollout 0: step {rep.failure.step}, where pole failed for good"


def test_a_landing_that_fails_at_touchdown_shows_its_last_frame(tmp_path):
    ledger = _campaign(tmp_path, "--controller", "random")
    rep = replay_rollout(ledger, 0, at_failure=True)
    assert rep.matches and not rep.recorded.safe
    assert rep.failure is None and len(rep.frames) == 1  # touchdown quantities cross nowhere: the end
    assert np.array_equal(rep.frames[0], replay_rollout(ledger, 0, every=10**6).frames[-1])
    # No exhaust in a still: Gymnasium ages its particles only as it draws a frame, so between
    # sparse frames every puff of the episode piled up in the picture (R > G = B: a particle's colour).
    r, g, b = (rep.frames[0][..., c].astype(int) for c in range(3))
    assert not np.any((r > g) & (g == b) & (g > 40))
    animation = replay_rollout(ledger, 0, every=1).frames  # an animation keeps them, aging as Gymnasium does
    assert any(np.any((f[..., 0].astype(int) > f[..., 1]) & (f[..., 1] == f[..., 2]) & (f[..., 1] > 40))
               for f in animation)
