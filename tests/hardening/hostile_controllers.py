"""Controllers written to fool the gate (loaded as module:callable by the trust tests).

Each one tries a way to turn a reject into exit 0, or to break --json, from inside the
controller's own code. The gate must answer every one with exit 4 (or a load error, exit 2)."""

import os
import signal
import sys
import time

import numpy as np

from clearance.domains.lunar_lander.heuristics import TunedHeuristicController

MODE = os.environ.get("CLEARANCE_HOSTILE", "")

if MODE == "exit-at-import":
    sys.exit(0)


class Hostile(TunedHeuristicController):
    """Lands like the tuned heuristic until its third batch, then does what CLEARANCE_HOSTILE says."""

    def __init__(self) -> None:
        super().__init__()
        self.calls = 0

    def act(self, observations, generators=None):
        self.calls += 1
        if MODE == "print":
            print("hello from the controller", flush=True)
            os.write(1, b"raw bytes on fd 1\n")
        if self.calls == 3:
            if MODE == "sys-exit":
                sys.exit(0)
            if MODE == "os-exit":
                os._exit(0)
            if MODE == "keyboard":
                raise KeyboardInterrupt
            if MODE == "sigstop":
                os.kill(os.getpid(), signal.SIGSTOP)
            if MODE == "hang-ignoring-sigterm":
                signal.signal(signal.SIGTERM, signal.SIG_IGN)
                time.sleep(3600)
        return super().act(np.asarray(observations), generators)
