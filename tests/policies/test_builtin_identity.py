"""The identity of a built-in controller covers the law it runs, not only its own class body."""

import importlib.util
import inspect
import sys

import numpy as np

from clearance.domains import get_domain
from clearance.policies.builtin_identity import builtin_identity
from clearance.policies.loader import load_controller_here

LAW = '''
class Law:
    GAINS = {{"k": 1.0}}

    def act(self, observations, generators=None):
        return observations[:, :2] * {factor}


class Gains(Law):
    GAINS = {{"k": 2.0}}
'''


def _module(tmp_path, name, factor):
    path = tmp_path / f"{name}.py"
    path.write_text(LAW.format(factor=factor))
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def test_a_changed_parent_law_changes_the_identity_of_a_subclass_that_only_sets_gains(tmp_path):
    a, b = _module(tmp_path, "law_a", 0.5), _module(tmp_path, "law_b", 0.25)
    assert inspect.getsource(a.Gains) == inspect.getsource(b.Gains)  # the subclass bodies are the same
    assert builtin_identity(a.Gains) != builtin_identity(b.Gains)
    assert builtin_identity(a.Gains) == builtin_identity(a.Gains)


def test_the_heuristic_built_ins_share_one_law_and_differ_by_their_gains():
    domain = get_domain("lunar-lander")
    names = ["heuristic", "tuned-heuristic", "expert-heuristic", "expert-heuristic-2"]
    loaded = [load_controller_here(n, domain) for n in names]
    assert len({c.sha256 for c in loaded}) == len(names)
    assert len({type(c.controller).act for c in loaded}) == 1
    obs = np.random.default_rng(0).normal(size=(64, 8))
    obs[:, 6:] = 0.0
    actions = [c.controller.act(obs) for c in loaded]
    assert all(not np.array_equal(actions[0], a) for a in actions[1:])
