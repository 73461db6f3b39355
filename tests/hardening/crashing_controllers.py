"""Controllers that fail the hard way, for the fault tests (loaded as module:callable)."""

import os

import numpy as np

from clearance.domains.lunar_lander.heuristics import TunedHeuristicController

FLAG = os.environ.get("CLEARANCE_TEST_DIE_FLAG", "")


class DiesInWorker(TunedHeuristicController):
    """Kills its worker process (os._exit, as a segfault would) while the flag file exists."""

    def act(self, observations, generators=None):
        if FLAG and os.path.exists(FLAG) and os.getpid() != int(os.environ.get("CLEARANCE_TEST_PARENT", "0")):
            if np.any(np.asarray(observations)[:, 1] < 0.5):
                os._exit(3)
        return super().act(observations, generators)
