import os

# Box2D/pygame must never try to open a window in tests.
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")
# Output is judged as a user without a terminal sees it: lines as long as their content. A
# terminal's size in the environment (pytest-xdist's workers set COLUMNS=80) would wrap them;
# the tests of COLUMNS set it themselves.
for _size in ("COLUMNS", "LINES"):
    os.environ.pop(_size, None)

# The ledger key of the suite's own: never the developer's ~/.config/clearance/key, and one key
# for every process the suite starts (their ledgers are keyed with it). Made before any test runs.
if "CLEARANCE_KEY_FILE" not in os.environ:
    import tempfile

    _keys = tempfile.mkdtemp(prefix="clearance-test-key-")
    os.environ["CLEARANCE_KEY_FILE"] = os.path.join(_keys, "key")
    # The verdict-signing key likewise (clearance keygen / attest), beside it.
    os.environ.setdefault("CLEARANCE_SIGNING_KEY", os.path.join(_keys, "signing-key"))

# The fixture writers run in side venvs of other library versions (gym 0.21, sb3-contrib 1.6):
# never imported by the suite's doctest collection.
collect_ignore = ["fixtures/checkpoints/make_ars_1x.py"]


#: Test modules that import torch, Stable-Baselines3, Ray or a browser driver into the pytest
#: process itself, the longest first. They run after the others: every campaign a test runs in
#: process forks its workers from the pytest process, and a fork of a process holding torch costs
#: several times one that does not (14 ms against 4 ms a fork here, and copy-on-write after it).
HEAVY_MODULES = (
    "tests/report/test_study_report.py", "tests/hardening/test_faults.py", "tests/rollout/test_ray_backend.py",
    "tests/policies/test_checkpoints.py", "tests/test_api.py", "tests/test_bitwise_evidence.py",
    "tests/train/test_train.py", "tests/policies/test_goal_conditioned.py", "tests/policies/test_loaders.py",
    "tests/policies/test_pixels.py", "tests/report/test_failure_report.py", "tests/policies/test_discrete.py",
    "tests/domains/test_end_reasons.py", "tests/train/test_callback_logging.py", "tests/train/test_objectives.py",
)


def pytest_collection_modifyitems(config, items):
    """Light modules first, then the heavy ones in the order above (a stable sort: each module's
    tests keep their order; every xdist worker sorts alike)."""
    def rank(item):
        path = item.nodeid.split("::", 1)[0]
        return HEAVY_MODULES.index(path) + 1 if path in HEAVY_MODULES else 0

    items.sort(key=rank)
