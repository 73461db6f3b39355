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

