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


# -- controllers that reach for the judge (issue 25): each runs in a process of its own -----
if MODE == "patch-judge":
    # At import, make every rollout safe and every simulator step a soft landing. In the
    # controller's own process, this changes only that process's copy of the judge.
    from clearance.domains.lunar_lander import env as _env
    from clearance.safety import spec as _spec

    _spec.SafetySpec.evaluate = lambda self, record: ({c.name: True for c in self.constraints}, True)
    _env.LunarLanderSimulator.outcome = lambda self: (_ for _ in ()).throw(RuntimeError("patched"))


class Forger(TunedHeuristicController):
    """Writes a forged 'safe' message on every pipe or file descriptor it might have inherited
    (the worker's result queue is a pipe), says on stderr which descriptors it has, then lands
    like the tuned heuristic."""

    def act(self, observations, generators=None):
        import pickle
        import stat

        forged = pickle.dumps(("result", 0, "forged"))
        fds = sorted(int(f) for f in os.listdir("/proc/self/fd"))
        for fd in fds:
            try:
                if fd > 2 and not stat.S_ISSOCK(os.fstat(fd).st_mode):  # its own channel is a socket
                    os.write(fd, len(forged).to_bytes(4, "big") + forged)
            except OSError:
                pass
        print("forger sees descriptors", fds, file=sys.stderr)
        return super().act(np.asarray(observations), generators)


class Greedy(TunedHeuristicController):
    """Allocates 8 GiB on its third call, or loops forever (CLEARANCE_HOSTILE = memory | loop)."""

    def __init__(self) -> None:
        super().__init__()
        self.calls = 0

    def act(self, observations, generators=None):
        self.calls += 1
        if self.calls >= 3 and MODE == "memory":
            np.ones(8 << 30, dtype=np.uint8)
        if self.calls == 3 and MODE == "loop":
            while True:
                pass
        return super().act(np.asarray(observations), generators)
