"""The ledger as a file: which path it is (a symlink is the file it names), what may be opened
(a regular SQLite file, one name to write), one writer at a time (a lock beside it), the
connection (WAL for a writer; immutable on a read-only medium), and whether it is still the
file the campaign began with."""

from __future__ import annotations

import os
import sqlite3
from pathlib import Path
from typing import IO

from clearance.errors import InvalidInputError, LedgerError, RuntimeFailure, expected

#: Lock files this process holds (a second Ledger on the same file here is refused too).
_HELD: set[str] = set()


def existing_ledger(path: str | Path) -> Path:
    """``path`` as a ledger a read-only command may open; InvalidInputError (exit 2) otherwise."""
    path = Path(path)
    if not path.is_file():
        raise InvalidInputError(expected("an existing ledger file", str(path)))
    return path


def ledger_path(given: Path, *, create: bool, readonly: bool) -> tuple[Path, bool]:
    """(the file the ledger is, whether it holds a ledger already), refused in one line when it
    cannot be one: a FIFO or device, a directory, a missing file without ``create``, a file that
    is not SQLite, a missing directory, or (to write) a file with several names."""
    # Locks and checks act on the real file: a symlink to a ledger is that ledger.
    try:
        path = given.resolve() if given.is_symlink() else given
    except (RuntimeError, OSError) as exc:  # a symlink loop
        raise LedgerError(expected("a ledger path that leads to a file", f"{given} ({exc.__class__.__name__}: "
                                   f"{getattr(exc, 'strerror', None) or exc})"[:300])) from None
    exists = path.exists()
    if exists and not (path.is_file() or path.is_dir()):
        raise LedgerError(expected("a regular file as the ledger", f"{given} (a FIFO, device or socket)"))
    if not exists and not create:
        raise LedgerError(expected("an existing ledger file", str(path)))
    if exists and path.is_dir():
        raise LedgerError(expected("a ledger file path", f"{path} (a directory)"))
    if exists and path.is_file() and path.stat().st_size == 0:
        exists = False  # an empty file (e.g. `touch`ed) holds no evidence: start a ledger in it
    if exists:
        _check_header(path)
    elif not path.parent.exists():
        raise LedgerError(expected("a ledger path in an existing directory", str(path)))
    if exists and not readonly and path.stat().st_nlink > 1:
        # Two names for one file: two processes could each take "its" lock and write at once.
        raise LedgerError(expected("a ledger with one name to write (st_nlink 1)",
                                   f"{given} ({path.stat().st_nlink} hard links)"))
    return path, exists


def _check_header(path: Path) -> None:
    try:
        with open(path, "rb") as fh:
            head = fh.read(16)
    except OSError as exc:
        raise LedgerError(expected("a readable ledger file", f"{path} ({exc.__class__.__name__})")) from None
    if head != b"SQLite format 3\x00":
        raise LedgerError(expected("a clearance ledger (SQLite file)", f"{path} (not SQLite)"))


class WriteLock:
    """One writer per ledger: an exclusive lock on ``LEDGER.lock`` for as long as it is open.

    SQLite would let two campaigns interleave their commits; two writers of one ledger are
    always a mistake (a second ``--resume`` of a running campaign would duplicate its work), so
    the second one is refused at once. The lock is a POSIX record lock (``lockf``): it belongs
    to this process only, so forked rollout workers never hold it, and it is released when the
    process dies, however it dies. A set of the paths this process holds refuses a second
    writer inside the same process too.
    """

    def __init__(self, path: Path) -> None:
        import fcntl

        real = path.resolve()
        lock_path = real.with_name(real.name + ".lock")
        self._key = str(lock_path)
        if self._key in _HELD:
            raise LedgerError(expected("a ledger no other writer has open", f"{path} (open in this process)"))
        try:
            fh: IO[str] = open(lock_path, "a")
        except OSError as exc:
            raise LedgerError(expected("a writable ledger directory", f"{lock_path.parent} ({exc.__class__.__name__})")) from None
        try:
            fcntl.lockf(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            raise LedgerError(expected("a ledger no other process is writing", f"{path} (locked by another "
                                       "clearance process)")) from None
        _HELD.add(self._key)
        self._fh: IO[str] | None = fh

    def release(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None
            _HELD.discard(self._key)


def connect(path: Path, *, readonly: bool) -> sqlite3.Connection:
    """The ledger's connection: autocommit, rows by name, foreign keys; a writer's in WAL mode."""
    uri = f"file:{path}?mode=ro" if readonly else f"file:{path}"
    if readonly and not os.access(path.parent, os.W_OK):
        # A read-only medium: SQLite cannot make the -shm it wants for WAL; nothing can change
        # the file there, so it may be read as immutable.
        uri += "&immutable=1"
    conn = sqlite3.connect(uri, uri=True, timeout=5.0, isolation_level=None)
    conn.row_factory = sqlite3.Row
    if not readonly:
        conn.execute("PRAGMA journal_mode=WAL")
        # NORMAL in WAL mode: a committed row survives a killed process (not a power cut).
        conn.execute("PRAGMA synchronous=NORMAL")
    conn.execute("PRAGMA foreign_keys=ON")
    return conn


def file_identity(path: Path) -> tuple[int, int] | None:
    """(device, inode) of the file at ``path`` now (None: there is none)."""
    try:
        st = path.stat()
    except OSError:
        return None
    return st.st_dev, st.st_ino


def check_in_place(path: Path, identity: tuple[int, int] | None) -> None:
    """Refuse (exit 4) when ``path`` no longer names the file the ledger writes: it was removed
    or replaced while the campaign ran, and a verdict would name evidence that no longer exists
    where the user will look for it."""
    if identity is not None and file_identity(path) != identity:
        raise RuntimeFailure(expected(f"the ledger {path} in place to the end of the campaign",
                                      "it was removed or replaced while the campaign ran: no verdict"))
