"""Benchmark: streaming 10^6 synthetic rollouts into a ledger — write rate and peak memory.

Rows are generated lazily (nothing held in memory), written the way ``validate`` writes
them (one committed row at a time) and, for comparison, in one transaction per 10,000
rows. Peak RSS is sampled every 100,000 rows to show that memory stays flat.

    .venv/bin/python bench/ledger.py [--rows 1000000]
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

from clearance.evidence import Ledger
from clearance.evidence.records import RolloutResult

IDENTITY = dict(domain="bench", controller={"name": "synthetic", "sha256": "0" * 64}, spec={"s": 1},
                conditions={"c": 1}, rule={"r": 1}, mode="fixed", master_seed=0, on_error="fail", versions={})


def synthetic(n: int):
    for i in range(n):
        yield RolloutResult(index=i, seed=(i * 2654435761) % 2**32,
                            conditions={"gravity": -10.0 + (i % 7) * 0.1, "wind_power": (i % 13) * 0.5},
                            record={"x": 0.01 * (i % 5), "vz": -0.1, "theta": 0.02, "vx": 0.03, "c_left": 1.0,
                                    "c_right": 1.0},
                            flags={"position": True, "vertical_speed": True, "pitch": i % 17 != 0,
                                   "horizontal_speed": True, "left_contact": True, "right_contact": True},
                            safe=i % 17 != 0, reward=200.0 + i % 50, length=250, end_reason="rest",
                            wall_seconds=0.01)


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def run(rows: int, batch: int | None) -> tuple[float, list[float]]:
    path = Path(tempfile.mkdtemp()) / "bench.sqlite"
    samples = []
    with Ledger(path) as led:
        cid = led.create_campaign(**IDENTITY)
        t0 = time.perf_counter()
        if batch is None:
            for k, r in enumerate(synthetic(rows)):
                led.add_rollout(cid, r)
                if k % 100_000 == 0:
                    samples.append(rss_mb())
        else:
            gen = synthetic(rows)
            for start in range(0, rows, batch):
                led.add_rollouts(cid, (next(gen) for _ in range(min(batch, rows - start))))
                if start % 100_000 == 0:
                    samples.append(rss_mb())
        wall = time.perf_counter() - t0
        assert led.count(cid) == rows
    return rows / wall, samples


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=1_000_000)
    args = ap.parse_args()
    for label, batch in (("one commit per row (as validate)", None), ("one transaction per 10,000 rows", 10_000)):
        rate, samples = run(args.rows, batch)
        print(f"{label:34s} {rate:9.0f} rows/s; peak RSS every 100k rows (MB): "
              + " ".join(f"{s:.0f}" for s in samples))
    print("goal: memory flat and ≥ 20,000 rows/s")


if __name__ == "__main__":
    main()
