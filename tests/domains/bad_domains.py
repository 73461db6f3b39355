"""Broken domain factories for the plug-in tests."""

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
