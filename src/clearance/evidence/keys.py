"""The per-user secret key that keys a ledger's chain (HMAC-SHA-256), so that a forger who knows
the unkeyed chain — anyone who can read this code — cannot write rows, a decision or an audit
that verify.

The SHA-256 chain (``chain.py``) stays what it is: anyone can check it, and it catches edits by
someone who did not recompute it. On top of it, every row, every campaign seal and every audit
record of a keyed campaign carries a *tag*, the HMAC of its digest under the key. Without the
key no tag can be made; with another key a campaign reads as "keyed with another key" (shown,
never resumed). ``clearance audit`` re-simulates rows and needs no key.

The key is 32 random bytes (hex) in ``$CLEARANCE_KEY_FILE``, else
``$XDG_CONFIG_HOME/clearance/key`` (``~/.config/clearance/key``): created on first use, outside
every ledger, readable only by its owner (a key others can read is refused, as ssh refuses
one). A CI job points ``CLEARANCE_KEY_FILE`` at its secret. The same key material is what a
signed verdict will use.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
from dataclasses import dataclass
from pathlib import Path

from clearance.errors import LedgerError, expected

KEY_ENV = "CLEARANCE_KEY_FILE"
#: Bytes of secret in a key file (written as hex).
KEY_BYTES = 32


@dataclass(frozen=True)
class Key:
    """A ledger key: its secret and its public id (recorded with each keyed campaign)."""

    secret: bytes = bytes(KEY_BYTES)
    #: A fingerprint that names the key without revealing it.
    id: str = ""

    def tag(self, *parts: str) -> str:
        """HMAC-SHA-256 of ``parts`` (joined by a unit separator), hex."""
        return hmac.new(self.secret, "\x1f".join(parts).encode(), hashlib.sha256).hexdigest()

    def verifies(self, tag: str | None, *parts: str) -> bool:
        return tag is not None and hmac.compare_digest(tag, self.tag(*parts))


def key_path() -> Path:
    given = os.environ.get(KEY_ENV)
    if given:
        return Path(given)
    base = os.environ.get("XDG_CONFIG_HOME") or os.path.join(os.path.expanduser("~"), ".config")
    return Path(base) / "clearance" / "key"


_CACHE: dict[tuple[str, int, int, int], Key] = {}


def load_key() -> Key:
    """This user's key, created (mode 0600) when there is none yet.

    Raises:
        LedgerError: the key file cannot be made, is readable by others, or is not a key.
    """
    path = key_path()
    if not path.exists():
        _create(path)
    try:
        st = path.stat()
    except OSError as exc:
        raise LedgerError(expected(f"a readable ledger key file ({KEY_ENV})", f"{path} ({exc.__class__.__name__})")) from None
    stamp = (str(path), st.st_mtime_ns, st.st_size, st.st_mode)  # read once a process, unless it changed
    cached = _CACHE.get(stamp)
    if cached is not None:
        return cached
    if st.st_mode & 0o077:
        raise LedgerError(expected(f"a ledger key file readable only by its owner (chmod 600 {path})",
                                   f"mode {oct(st.st_mode & 0o777)}"))
    try:
        text = path.read_text().strip()
        secret = bytes.fromhex(text)
    except (OSError, ValueError, UnicodeDecodeError):
        secret = b""
    if len(secret) != KEY_BYTES:
        raise LedgerError(expected(f"a ledger key file of {KEY_BYTES} hex bytes", str(path)))
    key = Key(secret, hashlib.sha256(b"clearance-key-id\x1f" + secret).hexdigest()[:16])
    _CACHE[stamp] = key
    return key


def _create(path: Path) -> None:
    """Write a new key atomically and exclusively (two processes starting at once keep one)."""
    try:
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        return
    except OSError as exc:
        raise LedgerError(expected(f"a writable place for the ledger key ({KEY_ENV} names one)",
                                   f"{path} ({exc.__class__.__name__})")) from None
    with os.fdopen(fd, "w") as fh:
        fh.write(secrets.token_hex(KEY_BYTES) + "\n")
