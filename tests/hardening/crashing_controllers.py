"""Controllers that fail the hard way, for the fault tests (loaded as module:callable)."""

import os

import numpy as np

from clearance.domains.lunar_lander.heuristics import TunedHeuristicController

FLAG = os.environ.get("CLEARANCE_TEST_DIE_FLAG", "")


class DiesInWorker(TunedHeuristicController):
    """Kills its worker process (os._exit, as a segfault would) while the flag file exists."""

    #: Its behaviour is its code: declared so that --resume accepts it.
    clearance_identity = "the tuned heuristic, code only"

    def act(self, observations, generators=None):
        if FLAG and os.path.exists(FLAG) and os.getpid() != int(os.environ.get("CLEARANCE_TEST_PARENT", "0")):
            if np.any(np.asarray(observations)[:, 1] < 0.5):
                os._exit(3)
        return super().act(observations, generators)


class DiesOnceInRayWorker(TunedHeuristicController):
    """Kills the Ray worker running it the first time it acts (the flag file is consumed first).

    The flag path and the driver's pid travel with the pickled controller, not the environment
    (Ray workers get the raylet's environment, fixed at ray.init)."""

    def __init__(self, flag: str, driver_pid: int) -> None:
        super().__init__()
        self.flag, self.driver_pid = flag, driver_pid

    def act(self, observations, generators=None):
        if self.flag and os.getpid() != self.driver_pid:
            try:
                os.unlink(self.flag)  # only one worker wins the unlink: it dies, the retry runs clean
            except FileNotFoundError:
                pass
            else:
                os._exit(1)
        return super().act(observations, generators)


class HangsInWorker(TunedHeuristicController):
    """Never returns once the lander is low (a hung controller), in worker processes only."""

    def act(self, observations, generators=None):
        import time

        if os.getpid() != int(os.environ.get("CLEARANCE_TEST_PARENT", "0")) and np.any(
                np.asarray(observations)[:, 1] < 0.5):
            time.sleep(3600)
        return super().act(observations, generators)


class HangsInRayWorker(TunedHeuristicController):
    """Hangs (ignoring SIGTERM) the first time it acts outside the driver: a stuck Ray worker."""

    def __init__(self, driver_pid: int) -> None:
        super().__init__()
        self.driver_pid = driver_pid

    def act(self, observations, generators=None):
        if os.getpid() != self.driver_pid:
            import signal
            import time

            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            time.sleep(3600)
        return super().act(observations, generators)


def lander_dying_in_worker():
    """The lunar lander whose simulator kills its worker (os._exit, as a segfault in the
    environment would) while the flag file exists: a worker death, not a controller's fault."""
    from clearance.domains.lunar_lander import LunarLanderDomain

    class _Dying(LunarLanderDomain):
        def make_simulator(self, render_mode=None):
            sim = super().make_simulator(render_mode)
            step = sim.step

            def dying_step(action):
                obs, done = step(action)
                if FLAG and os.path.exists(FLAG) and obs[1] < 0.5:
                    os._exit(3)
                return obs, done

            sim.step = dying_step
            return sim

    return _Dying()
