"""Reading a file within bounds, and writing one whole or not at all. Imports only ``clearance.errors``.

Every configuration and evidence file clearance reads as text (TOML rules, specs and
conditions, outcome files, RL Zoo YAML, JSON metadata) goes through :func:`read_input`:
a regular file only — a FIFO, a device (``/dev/zero``) or a directory is refused before a
byte is read, so nothing hangs or grows without bound — and at most ``limit`` bytes.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from clearance.errors import InvalidInputError, expected

#: The largest text input read (rule, spec and conditions files, outcome files, metadata).
MAX_INPUT_BYTES = 16 * 2**20


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISFIFO, "FIFO"), (stat.S_ISCHR, "character device"), (stat.S_ISBLK, "block device"),
                       (stat.S_ISSOCK, "socket"), (stat.S_ISDIR, "directory")):
        if test(mode):
            return name
    return "special file"


def read_input(path: str | Path, what: str, limit: int = MAX_INPUT_BYTES,
               error: type[InvalidInputError] = InvalidInputError) -> bytes:
    """The bytes of ``path`` if it is a regular file of at most ``limit`` bytes; else ``error``.

    Opened without blocking (a FIFO's open would wait for a writer) and checked on the open
    descriptor, so a path swapped after a check is still judged by what was opened."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as exc:
        raise error(expected(f"a readable {what}", f"{path} ({exc.__class__.__name__})")) from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise error(expected(f"a regular file as the {what}", f"{path} (a {_kind(info.st_mode)})"))
        if info.st_size > limit:
            raise error(expected(f"a {what} of at most {limit:,} bytes", f"{path} ({info.st_size:,} bytes)"))
        with os.fdopen(fd, "rb", closefd=False) as fh:
            data = fh.read(limit + 1)  # a file that grew after fstat is still cut here
    except OSError as exc:
        raise error(expected(f"a readable {what}", f"{path} ({exc.__class__.__name__})")) from None
    finally:
        os.close(fd)
    if len(data) > limit:
        raise error(expected(f"a {what} of at most {limit:,} bytes", f"{path} (more)"))
    return data


def read_input_text(path: str | Path, what: str, limit: int = MAX_INPUT_BYTES,
                    error: type[InvalidInputError] = InvalidInputError) -> str:
    """:func:`read_input` decoded as UTF-8 (one-line ``error`` when it is not)."""
    try:
        return read_input(path, what, limit, error).decode("utf-8")
    except UnicodeDecodeError:
        raise error(expected(f"a readable {what} (UTF-8 text)", str(path))) from None


def write_text_atomically(path: str | Path, text: str) -> None:
    """Write ``text`` beside ``path``, fsync it, then rename it over ``path``: a kill or a full
    disk leaves the old file (or none), never half a new one. Raises ``OSError``; the
    temporary file is removed on failure."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError:
        tmp.unlink(missing_ok=True)
        raise


#: ``--spec example:NAME`` / ``--conditions example:NAME``: a file shipped in the package.
EXAMPLE_PREFIX = "example:"
#: The kinds of shipped example, each a folder of TOML files in ``clearance/examples/``.
EXAMPLE_KINDS = ("specs", "conditions")


def examples(kind: str) -> dict[str, Path]:
    """The shipped examples of ``kind`` (``specs`` or ``conditions``): name → file."""
    from importlib.resources import files

    folder = Path(str(files("clearance") / "examples" / kind))
    return {p.stem: p for p in sorted(folder.glob("*.toml"))}


def example_file(kind: str, ref: str | Path) -> str | Path:
    """``example:NAME`` → the shipped example file ``NAME`` of ``kind``; any other ``ref`` unchanged.

    Raises:
        InvalidInputError: no shipped example of that name (the names are listed).
    """
    if not (isinstance(ref, str) and ref.startswith(EXAMPLE_PREFIX)):
        return ref
    name, shipped = ref[len(EXAMPLE_PREFIX):].removesuffix(".toml"), examples(kind)
    if name not in shipped:
        raise InvalidInputError(expected(f"one of the shipped example {kind} {sorted(shipped)} "
                                         f"(clearance examples lists them)", name))
    return shipped[name]


#: ``--controller demo:NAME``: a policy shipped in the package (exported numpy format).
DEMO_PREFIX = "demo:"


def demo_policies() -> dict[str, Path]:
    """The policies shipped in the package (what ``clearance demo`` validates): name → folder."""
    from importlib.resources import files

    folder = Path(str(files("clearance") / "demo"))
    return {p.name: p for p in sorted(folder.iterdir()) if (p / "policy.json").is_file()}


def expand_source(source: object) -> object:
    """``demo:NAME`` → the folder of that shipped policy; any other controller source unchanged.

    Raises:
        InvalidInputError: no shipped policy of that name (the names are listed).
    """
    if not (isinstance(source, str) and source.startswith(DEMO_PREFIX)):
        return source
    name, shipped = source[len(DEMO_PREFIX):], demo_policies()
    if name not in shipped:
        raise InvalidInputError(expected(f"one of the shipped policies {sorted(shipped)}", name))
    return str(shipped[name])
