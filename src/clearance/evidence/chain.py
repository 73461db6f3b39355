"""The digest chain of a ledger (schema ≥ 2), and the check every read goes through.

Each rollout row's ``digest`` is the SHA-256 of the previous row's digest and the row's
content (``ROW_COLUMNS``); the first row chains from the campaign's ``digest`` (its identity,
``CAMPAIGN_COLUMNS``); the campaign's ``seal`` binds its status, decision and summary to the
chain's head when they were recorded. A changed, removed or reordered row, or a hand-edited
decision, breaks the chain. Digests cover values, not column names, so renaming a column
(schema 3: ``touchdown_json`` → ``record_json``) keeps every digest.
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Any

from clearance.errors import InvalidInputError, LedgerError, expected
from clearance.evidence.campaigns import REGIME_KEY, RegimeStopping
from clearance.evidence.shapes import check_row

if TYPE_CHECKING:
    from clearance.evidence.campaigns import Campaign
    from clearance.evidence.ledger import Ledger

#: The columns of a rollout row its digest covers, in order.
ROW_COLUMNS = ("idx", "seed", "safe", "reward", "length", "end_reason", "conditions_json", "record_json",
               "flags_json", "wall_seconds", "error", "extra_json")
#: The columns of a campaign row its digest covers (its identity; status has the seal).
CAMPAIGN_COLUMNS = ("id", "created_at", "domain", "controller_name", "controller_sha256", "controller_json",
                    "spec_json", "conditions_json", "rule_json", "mode", "master_seed", "on_error", "versions_json")


def _sha(*parts: Any) -> str:
    import hashlib

    return hashlib.sha256(json.dumps(parts, separators=(",", ":"), default=repr).encode()).hexdigest()


def campaign_digest(row: Any) -> str:
    return _sha("campaign", *(row[c] for c in CAMPAIGN_COLUMNS))


def row_digest(previous: str, values: tuple) -> str:
    """SHA-256 of the previous row's digest and this row's content.

    Each value enters as its ``repr`` (exact for floats, quoted and escaped for strings, so no
    two different rows share an encoding), joined by a unit separator: cheaper than JSON on
    the write path, where every committed rollout pays it."""
    import hashlib

    text = "\x1f".join([previous, *map(repr, values)])
    return hashlib.sha256(text.encode()).hexdigest()


def seal_digest(base: str, head: str, status: str, decision: str | None, stopping_time: int | None,
                summary_json: str | None) -> str:
    return _sha("seal", base, head, status, decision, stopping_time, summary_json)


def audit_digest(previous: str, head: str, at: str, checked_json: str, mismatches_json: str) -> str:
    """An audit record chains the campaign's previous audit (or its identity digest) and binds
    the rows' chain head it re-simulated, so an audit can be neither inserted, edited, removed
    from the middle, nor carried over to rows written after it (schema ≥ 4)."""
    return _sha("audit", previous, head, at, checked_json, mismatches_json)


def _bad(ledger: Ledger, campaign_id: int, what: str) -> LedgerError:
    return LedgerError(expected(f"an untampered ledger ({ledger.path}, campaign {campaign_id})", what))


def verify_campaign(ledger: Ledger, c: Campaign) -> None:
    """Check a campaign's chain, seal and row invariants; refuse naming the first bad row.

    Invariants: safe = all(flags); 0 ≤ idx < N_max of its rule; every JSON column parses;
    with schema ≥ 2, each row's digest chains the previous one from the campaign's digest,
    and the seal binds status, decision and summary to the chain's head. (That each seed
    is the one the seed tree gives its index is checked where the seed tree is known:
    ``clearance.campaign`` on resume, and ``clearance audit``.)
    """
    conn = ledger.conn
    crow = conn.execute("SELECT * FROM campaigns WHERE id = ?", (c.id,)).fetchone()
    chained = (ledger.schema_version or 1) >= 2
    if chained and crow["digest"] != campaign_digest(crow):
        raise _bad(ledger, c.id, "a campaign row whose identity was changed after it was written")
    n_max = c.rule.get("max_rollouts") if isinstance(c.rule, dict) else None
    head = crow["digest"] if chained else ""
    sealed_at, _, seal = ((crow["seal"] or "") if chained else "").partition(":")
    heads = {0: head}  # the chain's head after k rows, for the seal
    order = "seq" if chained else "idx"
    key = ledger.key() if ledger.keyed(c.id) else None
    if key is not None and not key.verifies(crow["tag"], "campaign", crow["digest"], crow["seal"] or ""):
        raise _bad(ledger, c.id, "a keyed campaign whose seal does not carry its key's tag (forged, or its chain "
                                 "recomputed without the key)")
    safe: dict[int, bool] = {}
    regimes: dict[int, Any] = {}
    for k, row in enumerate(conn.execute(f"{ledger.select_rollouts} WHERE campaign_id = ? ORDER BY {order}", (c.id,))):
        where = f"row {row['idx']}"
        try:
            parts = [json.loads(row[col]) if row[col] or col != "extra_json" else {}
                     for col in ("conditions_json", "record_json", "flags_json", "extra_json")]
        except (TypeError, ValueError, RecursionError):
            raise _bad(ledger, c.id, f"{where} with invalid JSON") from None
        check_row(c.id, row["idx"], *parts)  # each JSON column an object, the flags true or false
        flags = parts[2]
        if bool(row["safe"]) != all(bool(v) for v in flags.values()):
            raise _bad(ledger, c.id, f"{where} whose safe flag is not all of its constraint flags")
        if not isinstance(row["idx"], int) or row["idx"] < 0 or (isinstance(n_max, int) and row["idx"] >= n_max):
            raise _bad(ledger, c.id, f"{where} outside 0…N_max − 1")
        safe[row["idx"]] = bool(row["safe"])
        regimes[row["idx"]] = parts[3].get(REGIME_KEY)
        if chained:
            if row["seq"] != k or row["digest"] != row_digest(head, tuple(row[col] for col in ROW_COLUMNS)):
                raise _bad(ledger, c.id, f"{where} (written {k + 1}th) changed, removed or reordered")
            head = row["digest"]
            heads[k + 1] = head
            if key is not None and not key.verifies(row["tag"], "row", head):
                raise _bad(ledger, c.id, f"{where} (written {k + 1}th) without its key's tag (forged, or the chain "
                                         "recomputed without the key)")
    if chained:
        # Rows may follow the seal (status "running" is sealed at creation); the seal binds the
        # status and decision to the chain as it was when they were recorded.
        at = int(sealed_at) if sealed_at.isdigit() else -1
        if at not in heads or seal != seal_digest(crow["digest"], heads[at], crow["status"], crow["decision"],
                                                  crow["stopping_time"], crow["summary_json"]):
            raise _bad(ledger, c.id, "a status, decision or summary changed after it was recorded")
    check_decision(ledger, c, safe, regimes)


#: Statuses whose stored decision and summary were computed from the rows they are sealed with.
SUMMARIZED = ("decided", "undecided", "paused", "unverified")


def check_decision(ledger: Ledger, c: Campaign, safe: dict[int, bool], regimes: dict[int, Any] | None = None) -> None:
    """The stored decision, stopping time, S and n must be what the rows give under the rule
    (``stats.sequential.campaign_decision``; a campaign that stops on regimes, under its regime
    rule over the rows' recorded regimes): a summary is never believed over its rows, so a
    forged decision (an approve with no rows, a reject turned approve) is refused on every read."""
    if c.is_search or c.status not in SUMMARIZED or c.summary is None or c.decision is None:
        return
    from clearance.stats.sequential import campaign_decision

    prefix: list[int] = []
    while len(prefix) in safe:
        prefix.append(int(safe[len(prefix)]))
    try:
        rule = c.decision_rule()
    except (LedgerError, TypeError, ValueError, KeyError) as exc:
        raise _bad(ledger, c.id, f"a rule that does not parse ({exc.__class__.__name__})") from None
    try:
        stopping = c.regime_stopping
        got: Any = campaign_decision(rule, prefix, fixed=c.mode == "fixed") if stopping is None else \
            _regime_decision(rule, stopping, prefix, regimes or {})
    except (LedgerError, InvalidInputError) as exc:
        raise _bad(ledger, c.id, f"regimes its rows do not give a decision under ({str(exc)[:120]})") from None
    s = c.summary
    stored = (c.decision, s.get("successes"), s.get("trials"))
    if stored != (got.decision.value, got.successes, got.trials):
        raise _bad(ledger, c.id, f"a stored decision its rows do not give ({c.decision} at n = {s.get('trials')}, "
                                 f"S = {s.get('successes')}; the rows give {got.decision.value} at n = {got.trials}, "
                                 f"S = {got.successes})")


def _regime_decision(rule: Any, stopping: RegimeStopping, prefix: list[int], regimes: dict[int, Any]) -> Any:
    """The decision of a campaign that stops on regimes, over its rows' recorded regimes."""
    from clearance.stats.regime_sequential import regime_campaign_decision, regime_stopping_rule

    recorded: list[int] = []
    for i in range(len(prefix)):
        k = regimes.get(i)
        if not isinstance(k, int) or isinstance(k, bool):
            raise LedgerError(expected("every row with its regime", f"row {i} with {k!r}"))
        recorded.append(k)
    return regime_campaign_decision(regime_stopping_rule(rule, stopping.look_every), recorded, prefix, stopping.count)
