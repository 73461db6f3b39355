"""Seeds of a campaign: every random draw traces to ``SeedSequence(master_seed)``.

Rollout i uses the child ``SeedSequence(master_seed, spawn_key=(i,))`` — the same as
``SeedSequence(master_seed).spawn(i + 1)[i]``, but in O(1) — and splits it into four
independent streams: the operating condition ζ, the environment's reset seed, the
sensor noise, and the controller's own randomness. So rollout i is a pure function of
(controller, spec, distribution, master seed, i), whichever worker runs it and in
whatever order.

Training draws from ``spawn_key=(TRAINING_STREAM, …)`` (see ``train/``), a branch of the
seed tree no validation index can reach: validation keys are (i,) with i < 2**31.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from clearance.errors import InvalidInputError, LedgerError, expected

#: First spawn-key element reserved for training environments (never a rollout index).
TRAINING_STREAM = 2**31 + 7
#: First spawn-key element of the master seeds ``clearance select`` gives candidates with
#: independent seeds (never a rollout index, never the training stream).
CANDIDATE_STREAM = 2**31 + 11
#: First spawn-key element of a search's own draws (``clearance falsify`` / ``estimate``:
#: the proposals, never a rollout's nuisance, which stays on the rollout's own branch).
SEARCH_STREAM = 2**31 + 13
MAX_INDEX = 2**31 - 1


@dataclass(frozen=True)
class RolloutSeeds:
    index: int
    env_seed: int
    condition_rng: np.random.Generator
    noise_rng: np.random.Generator
    controller_rng: np.random.Generator


def check_master_seed(seed: object) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) < 2**63:
        # The ledger stores it as SQLite's 64-bit signed INTEGER.
        raise InvalidInputError(expected("a master seed: an integer in [0, 2**63)", seed))
    return int(seed)


def candidate_master_seed(master_seed: int, candidate: int) -> int:
    """The master seed of candidate ``candidate``'s campaign when candidates get independent
    seeds: 63 bits of ``SeedSequence(master_seed, spawn_key=(CANDIDATE_STREAM, candidate))``."""
    state = np.random.SeedSequence(master_seed, spawn_key=(CANDIDATE_STREAM, candidate)).generate_state(2, np.uint32)
    return (int(state[0]) << 31 | int(state[1]) >> 1) & (2**63 - 1)


def rollout_seeds(master_seed: int, index: int) -> RolloutSeeds:
    """The four random streams of rollout ``index`` of a campaign seeded ``master_seed``."""
    if not 0 <= index <= MAX_INDEX:
        raise InvalidInputError(expected(f"a rollout index in [0, {MAX_INDEX}]", index))
    root = np.random.SeedSequence(master_seed, spawn_key=(index,))
    cond, env, noise, ctrl = root.spawn(4)
    return RolloutSeeds(
        index=index,
        env_seed=int(env.generate_state(1, dtype=np.uint32)[0]),
        condition_rng=np.random.default_rng(cond),
        noise_rng=np.random.default_rng(noise),
        controller_rng=np.random.default_rng(ctrl),
    )


#: The child of a rollout's node that seeds its environment's reset (``rollout_seeds``' second stream).
ENV_CHILD = 1


def tree_env_seed(master_seed: int, index: int) -> int:
    """Rollout ``index``'s reset seed from the seed tree, without the other three streams: the
    node ``SeedSequence(master_seed, spawn_key=(index, ENV_CHILD))`` is the child that
    ``rollout_seeds`` spawns (a child's key is its parent's plus its own position). ~12 µs where
    ``rollout_seeds`` takes ~70 µs, for what checks a row's seed (every row on resume and audit,
    every result a worker sends)."""
    if not 0 <= index <= MAX_INDEX:
        raise InvalidInputError(expected(f"a rollout index in [0, {MAX_INDEX}]", index))
    return int(np.random.SeedSequence(master_seed, spawn_key=(index, ENV_CHILD)).generate_state(1, dtype=np.uint32)[0])


def scenario_seed(conditions: Any, index: int) -> int | None:
    """The reset seed rollout ``index``'s scenario names (``Mixture.seed_at``: a scenario library's
    own cases); None where its conditions name none (the seed tree's)."""
    own = getattr(conditions, "seed_at", None)
    seed = own(index) if callable(own) else None
    return None if seed is None else int(seed)


def env_seed_of(master_seed: int, index: int, conditions: Any = None) -> int:
    """Rollout ``index``'s reset seed: its scenario's where it names one, else the seed tree's."""
    seed = scenario_seed(conditions, index)
    return seed if seed is not None else tree_env_seed(master_seed, index)


def nuisance_index(row: Any) -> int:
    """The seed-tree index a recorded row's nuisance came from: its own, except in a sensitivity
    design, whose rows say which (common random numbers across a design row)."""
    search = (getattr(row, "extra", None) or {}).get("search") or {}
    shared = search.get("nuisance_index")
    return int(shared) if isinstance(shared, int) and not isinstance(shared, bool) and 0 <= shared <= MAX_INDEX \
        else int(row.index)


def check_seeds(where: str, master_seed: int, rows: Iterable[Any], design: bool = False,
                conditions: Any = None) -> None:
    """Refuse ``rows`` (objects with ``index`` and ``seed``) if one's seed is not the one the seed
    tree (or its scenario, ``conditions``) gives its index: a tampered or foreign row. ``where``
    names the ledger and campaign."""
    for r in sorted(rows, key=lambda r: r.index):
        # Only a sensitivity design's rows may name another index's nuisance (the campaign's
        # mode says which campaigns are designs; a validation row never does).
        wanted = tree_env_seed(master_seed, nuisance_index(r)) if design else \
            env_seed_of(master_seed, r.index, conditions)
        if r.seed != wanted:
            raise LedgerError(expected(f"an untampered ledger ({where})",
                                       f"row {r.index} whose seed is not the one its index and master seed give"))
