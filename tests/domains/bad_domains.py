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
