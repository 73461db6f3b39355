"""User code for bench/throughput.py's ``module:callable`` arm: the benchmark's PPO zip (path in
CLEARANCE_BENCH_MODEL), read by clearance's numpy loader, returned from a factory — so it runs
as user code does, in a controller process of its own beside each worker."""

import os

from clearance.domains import get_domain
from clearance.policies import load_controller


def ppo():
    return load_controller(f"sb3:{os.environ['CLEARANCE_BENCH_MODEL']}", get_domain()).controller
