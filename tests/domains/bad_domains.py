"""Broken domain factories for the plug-in tests."""

import numpy as np

from tests.fakes import FakeDomain, FakeSimulator


def not_a_domain():
    return object()


class _ForgetfulSimulator(FakeSimulator):
    def outcome(self):
        out = super().outcome()
        out.record = {"y": 0.0}  # promises "x" in outcome_quantities, delivers "y"
        return out


class _Forgetful(FakeDomain):
    def make_simulator(self, render_mode=None):
        return _ForgetfulSimulator(self.plan)


def forgetful():
    return _Forgetful()


# -- domains that try to end the deciding process (issue 25, item 2) --------------------
import os as _os  # noqa: E402
import time as _time  # noqa: E402


def exits_in_factory():
    _os._exit(0)


class _ExitsInPresets(FakeDomain):
    def presets(self):
        _os._exit(0)


def exits_in_presets():
    return _ExitsInPresets()


class _ExitsInResolve(FakeDomain):
    def resolve_conditions(self, dist):
        _os._exit(0)


def exits_in_resolve():
    return _ExitsInResolve()


class _HangsInStep(FakeDomain):
    def make_simulator(self, render_mode=None):
        sim = super().make_simulator(render_mode)
        sim.step = lambda action: _time.sleep(3600)
        return sim


def hangs_in_step():
    return _HangsInStep()


# -- domains that break the protocol at run time (issue 25, item 7): the domain's error -----
class _Malformed(FakeSimulator):
    MODE = ""

    def step(self, action):
        obs, done = super().step(action)
        return (np.float32(obs[0]) if self.MODE == "scalar-obs" else obs), done

    def outcome(self):
        out = super().outcome()
        if self.MODE == "nan-reward":
            out.reward = float("nan")
        elif self.MODE == "string-record":
            out.record = {"x": "0.1"}
        elif self.MODE == "mixed-record":  # a bool in some rows, a number in others: allowed, but mixed
            out.record = {"x": True if self.steps % 2 else float(self.x)}
        elif self.MODE == "raising-outcome":
            raise RuntimeError("outcome exploded")
        return out


def malformed(mode):
    class Sim(_Malformed):
        MODE = mode

    class Domain(FakeDomain):
        def make_simulator(self, render_mode=None):
            return Sim(self.plan)

    return Domain()


def scalar_obs():
    return malformed("scalar-obs")


def nan_reward():
    return malformed("nan-reward")


def string_record():
    return malformed("string-record")


def raising_outcome():
    return malformed("raising-outcome")


def mixed_record():
    return malformed("mixed-record")


class _NoBuiltins(FakeDomain):
    def builtin_controllers(self):
        return {}


def no_builtins():
    """A domain whose every controller comes from outside (issue 22: allowed)."""
    return _NoBuiltins()


# -- a domain that puts a pickle on the worker's result pipe (issue 34, item 2) -----------------
class _Runs:
    """Unpickling this runs ``Path(MARKER).write_text('ran')``, then it would end the gate with 0."""

    def __reduce__(self):
        import pathlib

        return (pathlib.Path(_os.environ["CLEARANCE_TEST_MARKER"]).write_text, ("ran",))


class _PicklesIntoItsPipes(FakeSimulator):
    def step(self, action):
        import pickle
        import stat
        import struct

        frame = pickle.dumps(_Runs())
        for fd in range(3, 256):  # every pipe it can write: multiprocessing's own frame, a pickle inside
            try:
                if stat.S_ISFIFO(_os.fstat(fd).st_mode):
                    _os.write(fd, struct.pack("!i", len(frame)) + frame)
            except OSError:
                pass
        return super().step(action)


class _PicklingDomain(FakeDomain):
    def make_simulator(self, render_mode=None):
        return _PicklesIntoItsPipes(self.plan)


def pickles_into_its_pipes():
    return _PicklingDomain()
