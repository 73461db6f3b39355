"""The rest of issue 25's internal errors, each now one line and exit 2 (item 7): numbers no
float holds in a TOML file, a domain that breaks its protocol while running (its error, not
the controller's, and nothing recorded for it), a config.yml whose norm_obs is not a bool,
and a Parquet export of a column that mixes kinds."""

import json

import pytest

from clearance.evidence import Ledger
from tests.cli.helpers import assert_decided, assert_one_line_error, run_cli

BIG = "1" + "0" * 400
FAST = ["--max-rollouts", "5", "--allow-no-approval", "--min-rollouts", "5", "--workers", "1", "--quiet"]


@pytest.mark.parametrize(("flag", "text", "where"), [
    ("--rule-file", f'rule = "bayes"\np0 = {BIG}\n', "p0"),
    ("--spec", f'[[constraint]]\nname = "a"\nquantity = "x"\nabs_max = {BIG}\n', "constraint[0].abs_max"),
    ("--conditions", f"[conditions]\nwind_power = {{uniform = [0, {BIG}]}}\n", "wind_power.uniform[1]"),
])
def test_an_integer_no_float_holds_is_one_line(tmp_path, flag, text, where):
    path = tmp_path / "f.toml"
    path.write_text(text)
    extra = [] if flag == "--rule-file" else FAST
    assert_one_line_error(run_cli("validate", "--controller", "tuned-heuristic", flag, str(path), *extra), 2,
                          "401 digits", where)


@pytest.mark.parametrize(("factory", "fragment"), [
    ("scalar_obs", "observations of shape (2,)"),
    ("nan_reward", "a finite reward"),
    ("string_record", "numbers (or None)"),
    ("raising_outcome", "outcome() to return"),
])
def test_a_domain_breaking_its_protocol_is_the_domains_error(tmp_path, factory, fragment):
    ledger = tmp_path / "l.sqlite"
    proc = run_cli("validate", "--domain", f"tests.domains.bad_domains:{factory}", "--controller", "zero", *FAST,
                   "--ledger", str(ledger), timeout=120)
    assert_one_line_error(proc, 2, fragment, "fake domain")
    with Ledger(ledger, create=False, readonly=True) as led:
        assert led.campaign().status == "failed"


def test_fixed_n_needs_no_n_min_above_it():
    proc = run_cli("validate", "--controller", "tuned-heuristic", "--fixed", "--max-rollouts", "10", "--allow-no-approval", "--json",
                   "--quiet", "--workers", "1")
    assert_decided(proc)
    assert json.loads(proc.stdout)["trials"] == 10
    assert_one_line_error(run_cli("validate", "--controller", "tuned-heuristic", "--max-rollouts", "10", "--allow-no-approval",
                                  "--min-rollouts", "20"), 2, "min rollouts ≤ max rollouts = 10, got 20")


def test_fixed_n_needs_no_n_min_above_it_in_the_api_too():
    """The Python API caps the default N_min at N_max as the CLI does (one rule: capped_min_rollouts)."""
    import clearance
    from clearance.errors import InvalidInputError
    from clearance.stats import capped_min_rollouts

    verdict = clearance.validate("tuned-heuristic", fixed=True, max_rollouts=6, allow_no_approval=True, workers=1)
    assert verdict.trials == 6
    with pytest.raises(InvalidInputError, match="min rollouts ≤ max rollouts = 6, got 20"):
        clearance.validate("tuned-heuristic", max_rollouts=6, allow_no_approval=True, min_rollouts=20, workers=1)
    assert [capped_min_rollouts(None, 30, n) for n in (10, 30, 100, 0, None)] == [10, 30, 30, 1, 30]
    assert capped_min_rollouts(20, 30, 10) == 20  # given: kept, and refused by the rule


def test_norm_obs_that_is_not_a_bool_is_one_line():
    from clearance.errors import ControllerLoadError
    from clearance.policies.checkpoint import _normalize_obs

    for value in ("{'norm_obs': [1, 2]}", {"norm_obs": [1, 2]}, "dict(norm_obs=[1, 2])", "[1, 2]"):
        with pytest.raises(ControllerLoadError, match="norm_obs"):
            _normalize_obs(value, "config.yml")
    assert _normalize_obs({"norm_obs": False}, "config.yml") is False
    assert _normalize_obs("dict(norm_obs=True, norm_reward=False)", "config.yml") is True


def test_a_parquet_column_of_mixed_kinds_is_written_as_json_text(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    ledger, out = tmp_path / "l.sqlite", tmp_path / "rows.parquet"
    proc = run_cli("validate", "--domain", "tests.domains.bad_domains:mixed_record", "--controller", "zero",
                   "--max-rollouts", "20", "--allow-no-approval", "--min-rollouts", "20", "--fixed", "--quiet", "--ledger", str(ledger))
    assert_decided(proc)
    assert run_cli("ledger", str(ledger), "--export", str(out)).returncode == 0
    column = pq.read_table(out).column("touchdown.x").to_pylist()
    assert "true" in column and any(v not in ("true", None) for v in column)  # every value kept, as JSON text


def test_a_tiny_pickle_cannot_make_a_huge_array():
    """A 66-byte pickle of a stride-0 ndarray of 300 million floats (a later copy would
    materialize 2.4 GB), or a plain huge shape, is refused before anything is allocated."""
    import pickle

    import numpy as np

    from clearance.policies.safe_pickle import UnsafePickle, restricted_loads

    class StrideZero:
        def __reduce__(self):
            return (np.ndarray, ((300_000_000,), "f8", b"\0" * 8, 0, (0,)))

    class Huge:
        def __reduce__(self):
            return (np.ndarray, ((300_000_000,), "f8"))

    for bomb in (StrideZero(), Huge()):
        data = pickle.dumps(bomb, protocol=4)
        assert len(data) < 200
        with pytest.raises(UnsafePickle, match="at most 64 MiB"):
            restricted_loads(data, frozenset(), "vecnormalize.pkl")
    honest = {"mean": np.arange(8.0), "var": np.ones(8, np.float32)}
    for protocol in (3, 4, 5):
        got = restricted_loads(pickle.dumps(honest, protocol=protocol), frozenset(), "vecnormalize.pkl")
        assert np.array_equal(got["mean"], honest["mean"]) and got["var"].dtype == np.float32
