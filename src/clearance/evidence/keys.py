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

from clearance import _box
from clearance._box import KEY_ENV, key_path
from clearance.errors import LedgerError, expected

__all__ = ["KEY_BYTES", "KEY_ENV", "Key", "key_path", "load_key"]

#: Bytes of secret in a key file (written as hex).
KEY_BYTES = 32


@dataclass(frozen=True)
class Key:
    """A ledger key: its secret and its public id (recorded with each keyed campaign)."""

    secret: bytes | bytearray = bytes(KEY_BYTES)
    #: A fingerprint that names the key without revealing it.
    id: str = ""

    def tag(self, *parts: str) -> str:
        """HMAC-SHA-256 of ``parts`` (joined by a unit separator), hex."""
        return hmac.new(self.secret, "\x1f".join(parts).encode(), hashlib.sha256).hexdigest()

    def verifies(self, tag: str | None, *parts: str) -> bool:
        return tag is not None and hmac.compare_digest(tag, self.tag(*parts))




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
    secret = _read_secret(path)
    if len(secret) != KEY_BYTES:
        raise LedgerError(expected(f"a ledger key file of {KEY_BYTES} hex bytes", str(path)))
    digest = hashlib.sha256(b"clearance-key-id\x1f")
    digest.update(secret)
    key = Key(secret, digest.hexdigest()[:16])
    _CACHE[stamp] = key
    return key


_HEX = {c: int(chr(c), 16) for c in b"0123456789abcdefABCDEF"}


def _read_secret(path: Path) -> bytearray:
    """The key's bytes, read into mutable buffers only (no str, no bytes object of it lingers):
    a box zeroes them in every process that runs user code, which inherited them by fork."""
    raw = bytearray(4 * KEY_BYTES)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
        try:
            size = os.readv(fd, [raw])
        finally:
            os.close(fd)
    except OSError:
        return bytearray()
    start, end = 0, size
    while start < end and raw[start] in b" \t\r\n":
        start += 1
    while end > start and raw[end - 1] in b" \t\r\n":
        end -= 1
    values = [_HEX.get(c, -1) for c in memoryview(raw)[start:end]]  # small ints, cached
    ok = len(values) % 2 == 0 and min(values, default=-1) >= 0
    secret = bytearray(len(values) // 2 if ok else 0)
    for i in range(len(secret)):
        secret[i] = values[2 * i] * 16 + values[2 * i + 1]
    raw[:] = bytes(len(raw))
    values[:] = [0] * len(values)  # the list held (pointers to) the digits
    return secret if ok else bytearray()


def _forget() -> None:
    """Zero every key this process holds (in a process about to run user code)."""
    for key in _CACHE.values():
        if isinstance(key.secret, bytearray):
            key.secret[:] = bytes(len(key.secret))
    _CACHE.clear()


_box.on_enter(_forget)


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
