"""The box: what every process that runs user code enters before that code runs (issue 34).

User code — a ``module:callable`` controller, an SB3 zip unpickled with ``--trust-model-code``, a
plug-in domain, a module's import-time code in a probe child — runs as the user who runs the
gate. Without a box it could reach the deciding process (ptrace it, signal it, write into its
pipes through ``/proc``), the ledger, the installed package and the ledger key. In the box
(Linux; each layer where the kernel allows it, and the campaign records which held):

- **its own process group**, which it cannot leave (``setsid``/``setpgid`` are denied): when
  the gate ends the process, it ends the group, so a daemon it left behind ends with it;
- **non-dumpable, no new privileges, dies with its parent**: nothing it starts can ptrace it
  or gain privileges through a set-uid binary;
- **a user and a mount namespace** in which the ledger key file and the verdict-signing key read as empty (bind-mounted
  over by ``/dev/null``) and every capability is dropped;
- **a PID namespace** of which it is the init (PID 1), with a ``/proc`` of its own: it sees no
  other process (not the deciding process, not its worker), and when it ends, everything it
  started ends with it (the kernel kills a namespace whose init is gone). The process that
  entered stays outside as its keeper: it waits and passes the init's end on (its exit status,
  or its signal), so its parent sees the end it always saw;
- **Landlock**: no write anywhere but a scratch directory (its ``TMPDIR``), ``/dev/shm`` and
  ``/dev/null`` — not the ledger, not the package, not the user's home — no ptrace of a
  process outside its box, and (Landlock ABI ≥ 6) no signal to one;
- **a seccomp filter** (x86_64, aarch64 and riscv64: their tables in ``SECCOMP_ARCHES``) denying ``ptrace``, ``process_vm_readv/writev``, ``pidfd_getfd``, every
  mount call, ``unshare``/``setns`` and namespace flags of ``clone``, ``setsid``/``setpgid``,
  module and kexec loading, ``bpf``, ``perf_event_open``, keyrings and the terminal injection
  ``ioctl(TIOCSTI)``; without Landlock's signal scope, also every signal to a process but
  itself and its own group;
- **secrets scrubbed**: the ledger key the deciding process holds in memory (inherited by the
  fork) is zeroed before user code runs.

A process that forks user code makes itself non-dumpable first (the deciding process
included), so a boxed process cannot read it through ``/proc`` either. Imports only the
standard library.
"""

from __future__ import annotations

import ctypes
import errno
import os
import platform
import struct
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")

#: Called in a process as it enters the box, to zero secrets it inherited (the ledger key).
_SCRUBBERS: list[Callable[[], None]] = []
#: The box this process is in (inherited by its forks), None outside one.
_ENTERED: Isolation | None = None


@dataclass(frozen=True)
class Isolation:
    """Which layers of the box held in a process (the campaign records this)."""

    namespaces: bool
    landlock_abi: int
    signals_scoped: bool
    seccomp: bool
    secrets_hidden: bool
    #: Why a layer is missing, one short phrase each.
    missing: tuple[str, ...] = ()
    #: A PID namespace it is the init of, with its own /proc (recorded since this layer was added).
    pid_namespace: bool = False

    @property
    def complete(self) -> bool:
        """Every layer held: what ``--require-isolation`` asks for."""
        return self.namespaces and self.pid_namespace and self.landlock_abi >= 1 and self.seccomp and \
            self.secrets_hidden

    def describe(self) -> str:
        held = [name for name, ok in (("user+mount namespaces", self.namespaces),
                                      ("PID namespace", self.pid_namespace),
                                      (f"landlock ABI {self.landlock_abi}", self.landlock_abi >= 1),
                                      ("seccomp", self.seccomp), ("key hidden", self.secrets_hidden)) if ok]
        text = ", ".join(held) or "none"
        return text if not self.missing else f"{text}; missing: {'; '.join(self.missing)}"

    def to_json(self) -> dict[str, object]:
        return {**asdict(self), "missing": list(self.missing)}

    @classmethod
    def from_json(cls, data: object) -> Isolation:
        """A child's report (JSON it wrote): anything not the protocol reads as no box at all."""
        if not isinstance(data, dict):
            return cls(False, 0, False, False, False, ("the box was not entered",))
        abi, missing = data.get("landlock_abi"), data.get("missing")
        return cls(data.get("namespaces") is True, abi if type(abi) is int and 0 <= abi < 100 else 0,
                   data.get("signals_scoped") is True, data.get("seccomp") is True,
                   data.get("secrets_hidden") is True,
                   tuple(str(m)[:200] for m in missing[:10]) if isinstance(missing, list) else (),
                   data.get("pid_namespace") is True)


KEY_ENV = "CLEARANCE_KEY_FILE"


def key_path() -> Path:
    """The ledger key's file: ``$CLEARANCE_KEY_FILE``, else ``$XDG_CONFIG_HOME/clearance/key``
    (``~/.config/clearance/key``). It lives here because the box hides it."""
    given = os.environ.get(KEY_ENV)
    if given:
        return Path(given)
    return config_dir() / "key"


SIGNING_KEY_ENV = "CLEARANCE_SIGNING_KEY"


def config_dir() -> Path:
    """``$XDG_CONFIG_HOME/clearance`` (``~/.config/clearance``): where the user's keys live."""
    base = os.environ.get("XDG_CONFIG_HOME") or os.path.join(os.path.expanduser("~"), ".config")
    return Path(base) / "clearance"


def signing_key_path() -> Path:
    """The private key that signs verdicts (``clearance keygen``): ``$CLEARANCE_SIGNING_KEY``,
    else ``signing-key`` beside the ledger key's default. The box hides it as it hides the key."""
    given = os.environ.get(SIGNING_KEY_ENV)
    return Path(given) if given else config_dir() / "signing-key"


def secret_files() -> tuple[str, ...]:
    """Every file of the user's secrets a box hides (those that exist are bind-mounted over)."""
    return (str(key_path()), str(signing_key_path()))


def on_enter(scrub: Callable[[], None]) -> None:
    """Register ``scrub`` to run in every process as it enters the box (before user code)."""
    _SCRUBBERS.append(scrub)


def entered() -> Isolation | None:
    return _ENTERED


_libc = None


def _c() -> ctypes.CDLL:
    global _libc
    if _libc is None:
        _libc = ctypes.CDLL(None, use_errno=True)
    return _libc


def _prctl(option: int, arg: int = 0) -> None:
    if _c().prctl(option, ctypes.c_ulong(arg), ctypes.c_ulong(0), ctypes.c_ulong(0), ctypes.c_ulong(0)) != 0:
        raise OSError(ctypes.get_errno(), os.strerror(ctypes.get_errno()))


def harden() -> None:
    """Make this process non-dumpable: a same-user process can then neither ptrace it nor
    read or write its memory or descriptors through /proc (Linux; elsewhere a no-op)."""
    try:
        _prctl(4, 0)  # PR_SET_DUMPABLE, 0
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        pass


def die_with_parent() -> None:
    """Ask Linux to SIGKILL this process when its parent dies (a killed campaign leaves no orphans)."""
    try:
        _prctl(1, 9)  # PR_SET_PDEATHSIG, SIGKILL
    except (OSError, AttributeError):  # not Linux: workers also check getppid
        pass


def enter(scratch: str | None, writable: tuple[str, ...] = ()) -> Isolation:
    """Put this (freshly forked, single-threaded) process in the box, each layer where the
    kernel allows; which held. ``scratch`` is the directory it may write (its TMPDIR), and
    ``writable`` others the caller gave it for its answer (a replay's frames). In a process already boxed (a worker running a plug-in domain
    forks its controller), the inherited box stands: a box cannot be left, only narrowed."""
    global _ENTERED
    for scrub in _SCRUBBERS:
        scrub()
    die_with_parent()
    if _ENTERED is not None:
        harden()
        return _ENTERED
    missing: list[str] = []
    try:
        os.setpgid(0, 0)
    except OSError as exc:
        missing.append(f"own process group ({exc.strerror})")
    if scratch:
        for name in ("TMPDIR", "XDG_CACHE_HOME", "MPLCONFIGDIR"):
            os.environ[name] = scratch
        import tempfile

        tempfile.tempdir = scratch  # it may have cached /tmp before the fork
    if platform.system() != "Linux":
        _ENTERED = Isolation(False, 0, False, False, False, (f"not Linux ({platform.system()})",))
        return _ENTERED
    namespaces, hidden = _layer(lambda: _namespaces(secret_files(), missing), (False, False), "namespaces", missing)
    pid_namespace = namespaces and _layer(lambda: _become_init(missing), False, "PID namespace", missing)
    if namespaces:  # the user namespace granted every capability (mount, unmount, ...): given up
        _layer(_drop_capabilities, None, "capabilities", missing)
    harden()
    try:
        _prctl(38, 1)  # PR_SET_NO_NEW_PRIVS: required by Landlock and seccomp, and kept by every child
    except OSError as exc:
        missing.append(f"no new privileges ({exc.strerror})")
    abi, scoped = _layer(lambda: _landlock((scratch, *writable), missing), (0, False), "landlock", missing)
    seccomp = _layer(lambda: _seccomp(filter_signals=not scoped, missing=missing), False, "seccomp", missing)
    try:
        import resource

        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))  # a crash dumps no memory to disk
    except (ImportError, OSError, ValueError):
        pass
    _ENTERED = Isolation(namespaces, abi, scoped, seccomp, hidden, tuple(missing), pid_namespace)
    return _ENTERED


def parent_alive(parent: int) -> bool:
    """Whether this process's parent is still ``parent``. In a PID namespace the parent is outside
    it (``getppid`` is 0): the keeper's death kills this process (``die_with_parent``), so alive."""
    if _ENTERED is not None and _ENTERED.pid_namespace:
        return True
    return os.getppid() == parent


def _layer(build: Callable[[], T], failed: T, name: str, missing: list[str]) -> T:
    """One layer of the box, or ``failed`` (said in ``missing``) when this system cannot build it."""
    try:
        return build()
    except (OSError, AttributeError, ValueError, struct.error) as exc:
        missing.append(f"{name} ({exc.__class__.__name__}: {exc})"[:200])
        return failed


# -- user and mount namespaces ---------------------------------------------------------
CLONE_NEWNS, CLONE_NEWUSER, CLONE_NEWPID = 0x00020000, 0x10000000, 0x20000000
#: Whether this process's ``unshare`` made a PID namespace (its next child is that namespace's init).
_pid_unshared = False
MS_BIND, MS_REC, MS_PRIVATE = 0x1000, 0x4000, 0x40000
MS_NOSUID, MS_NODEV, MS_NOEXEC = 0x2, 0x4, 0x8


def _namespaces(key_files: tuple[str, ...], missing: list[str]) -> tuple[bool, bool]:
    """A user and a mount namespace with the key files hidden; (entered, keys hidden)."""
    keys = [k for k in key_files if os.path.isfile(k)]
    uid, gid = os.geteuid(), os.getegid()
    libc = _c()
    # A non-dumpable process's /proc/self files belong to root: its own uid_map would not be
    # writable. The fork inherited non-dumpable; it is set again right after (before user code).
    try:
        _prctl(4, 1)
    except OSError:
        pass
    global _pid_unshared
    _pid_unshared = libc.unshare(CLONE_NEWUSER | CLONE_NEWNS | CLONE_NEWPID) == 0
    if not _pid_unshared and libc.unshare(CLONE_NEWUSER | CLONE_NEWNS) != 0:
        missing.append(f"namespaces ({os.strerror(ctypes.get_errno())}: the kernel or a container refuses unshare)")
        return False, not keys
    try:
        for name, text in (("setgroups", "deny"), ("uid_map", f"{uid} {uid} 1"), ("gid_map", f"{gid} {gid} 1")):
            with open(f"/proc/self/{name}", "w") as fh:
                fh.write(text)
        if libc.mount(None, b"/", None, ctypes.c_ulong(MS_REC | MS_PRIVATE), None) != 0:
            raise OSError(ctypes.get_errno(), "making / private")
        for key in keys:
            if libc.mount(b"/dev/null", os.fsencode(key), None, ctypes.c_ulong(MS_BIND), None) != 0:
                raise OSError(ctypes.get_errno(), "hiding the key")
    except OSError as exc:
        missing.append(f"namespaces ({exc.strerror or exc})")
        return True, not keys
    return True, True


def _become_init(missing: list[str]) -> bool:
    """Fork into the PID namespace ``unshare`` made: the child is its init (PID 1) and goes on into
    the box with a ``/proc`` of its own; this process stays behind as its keeper and never
    returns. False (said in ``missing``) where no PID namespace was made."""
    if not _pid_unshared:
        missing.append("PID namespace (the kernel refused it: other processes stay visible)")
        return False
    harden()  # the keeper too: nothing may read it through /proc
    child = os.fork()
    if child != 0:
        _keep(child)
    die_with_parent()  # the keeper's end is this process's end (its descendants' with it)
    libc = _c()
    flags = ctypes.c_ulong(MS_NOSUID | MS_NODEV | MS_NOEXEC)
    if libc.mount(b"proc", b"/proc", b"proc", flags, None) != 0:
        missing.append(f"PID namespace (its /proc: {os.strerror(ctypes.get_errno())}; other processes stay visible)")
        return False
    return True


def _keep(child: int) -> None:
    """The keeper: wait for the init and end as it ended (its code, or its signal). Never returns."""
    import signal

    os.closerange(3, _open_max())  # only the init holds the box's pipes and sockets (close_range: one call)
    status = 1 << 8
    try:
        while True:
            try:
                _, status = os.waitpid(child, 0)
                break
            except InterruptedError:
                continue
    except BaseException:  # noqa: BLE001 - a signal's exception: the init dies with this process
        os._exit(1)
    if os.WIFSIGNALED(status):
        sig = os.WTERMSIG(status)
        signal.signal(sig, signal.SIG_DFL)
        os.kill(os.getpid(), sig)
    os._exit(os.WEXITSTATUS(status) if os.WIFEXITED(status) else 1)


def _open_max() -> int:
    try:
        return min(os.sysconf("SC_OPEN_MAX"), 1 << 16)
    except (OSError, ValueError):
        return 1024


def _drop_capabilities() -> None:
    """Give up the capabilities the new user namespace granted (mount, unmount, ...)."""
    header = struct.pack("<Ii", 0x20080522, 0)  # _LINUX_CAPABILITY_VERSION_3, this process
    data = bytes(24)  # two (effective, permitted, inheritable) triples, all empty
    _c().syscall(SECCOMP_ARCHES.get(platform.machine(), SECCOMP_ARCHES["aarch64"]).denied["capset"],
                 ctypes.c_char_p(header), ctypes.c_char_p(data))


# -- Landlock --------------------------------------------------------------------------
_LL_WRITE_FILE, _LL_TRUNCATE = 1 << 1, 1 << 14
#: Rights that change the file system (remove, make, rename across, truncate), by ABI.
_LL_WRITES = {1: (1 << 1) | sum(1 << b for b in range(4, 13)), 2: 1 << 13, 3: _LL_TRUNCATE}


def _landlock(writable: tuple[str | None, ...], missing: list[str]) -> tuple[int, bool]:
    """Restrict writes to the ``writable`` directories, /dev/shm and /dev/null; (ABI in force,
    signals scoped)."""
    libc = _c()
    abi = libc.syscall(444, None, ctypes.c_size_t(0), ctypes.c_uint32(1))  # LANDLOCK_CREATE_RULESET_VERSION
    if abi < 1:
        missing.append("landlock (not enabled in this kernel)")
        return 0, False
    handled = sum(bits for version, bits in _LL_WRITES.items() if abi >= version)
    scoped = 3 if abi >= 6 else 0  # LANDLOCK_SCOPE_ABSTRACT_UNIX_SOCKET | LANDLOCK_SCOPE_SIGNAL
    attr = struct.pack("<QQQ", handled, 0, scoped)[: 24 if abi >= 6 else 16 if abi >= 4 else 8]
    ruleset = libc.syscall(444, ctypes.c_char_p(attr), ctypes.c_size_t(len(attr)), ctypes.c_uint32(0))
    if ruleset < 0:
        missing.append(f"landlock ({os.strerror(ctypes.get_errno())})")
        return 0, False
    try:
        file_rights = _LL_WRITE_FILE | (_LL_TRUNCATE if abi >= 3 else 0)
        rules = [(path, handled) for path in (*writable, "/dev/shm")] + [("/dev/null", file_rights)]
        for path, rights in rules:
            if path and os.path.exists(path):
                fd = os.open(path, os.O_PATH | os.O_CLOEXEC)
                try:
                    rule = struct.pack("<Qi", rights, fd)  # struct landlock_path_beneath_attr (packed)
                    libc.syscall(445, ruleset, 1, ctypes.c_char_p(rule), 0)
                finally:
                    os.close(fd)
        if libc.syscall(446, ruleset, 0) != 0:
            missing.append(f"landlock ({os.strerror(ctypes.get_errno())})")
            return 0, False
    finally:
        os.close(ruleset)
    return abi, bool(scoped)


# -- seccomp ---------------------------------------------------------------------------
@dataclass(frozen=True)
class SeccompArch:
    """One architecture's system calls as the filter needs them: its ``AUDIT_ARCH_*`` value, the
    calls the box denies outright, and those it checks by argument (and ``read``, for tests)."""

    audit_arch: int
    denied: dict[str, int]
    calls: dict[str, int]


SYSCALLS_X86_64 = {
    "ptrace": 101, "process_vm_readv": 310, "process_vm_writev": 311, "pidfd_getfd": 438,
    "mount": 165, "umount2": 166, "pivot_root": 155, "open_tree": 428, "move_mount": 429, "fsopen": 430,
    "fsconfig": 431, "fsmount": 432, "fspick": 433, "mount_setattr": 442, "unshare": 272, "setns": 308,
    "setsid": 112, "setpgid": 109, "kexec_load": 246, "kexec_file_load": 320, "init_module": 175,
    "finit_module": 313, "delete_module": 176, "bpf": 321, "perf_event_open": 298, "keyctl": 250,
    "add_key": 248, "request_key": 249, "userfaultfd": 323, "capset": 126,
}
_NR = {"read": 0, "ioctl": 16, "clone": 56, "clone3": 435, "kill": 62, "tkill": 200, "tgkill": 234,
       "rt_sigqueueinfo": 129, "rt_tgsigqueueinfo": 297, "pidfd_open": 434, "pidfd_send_signal": 424}
#: The kernel's generic table (include/uapi/asm-generic/unistd.h), which aarch64 and riscv64 use.
SYSCALLS_GENERIC = {
    "ptrace": 117, "process_vm_readv": 270, "process_vm_writev": 271, "pidfd_getfd": 438,
    "mount": 40, "umount2": 39, "pivot_root": 41, "open_tree": 428, "move_mount": 429, "fsopen": 430,
    "fsconfig": 431, "fsmount": 432, "fspick": 433, "mount_setattr": 442, "unshare": 97, "setns": 268,
    "setsid": 157, "setpgid": 154, "kexec_load": 104, "kexec_file_load": 294, "init_module": 105,
    "finit_module": 273, "delete_module": 106, "bpf": 280, "perf_event_open": 241, "keyctl": 219,
    "add_key": 217, "request_key": 218, "userfaultfd": 282, "capset": 91,
}
_NR_GENERIC = {"read": 63, "ioctl": 29, "clone": 220, "clone3": 435, "kill": 129, "tkill": 130, "tgkill": 131,
               "rt_sigqueueinfo": 138, "rt_tgsigqueueinfo": 240, "pidfd_open": 434, "pidfd_send_signal": 424}
#: ``platform.machine()`` → its table (AUDIT_ARCH_X86_64, _AARCH64, _RISCV64: EM_* | 64-bit | LE).
SECCOMP_ARCHES = {
    "x86_64": SeccompArch(0xC000003E, SYSCALLS_X86_64, _NR),
    "aarch64": SeccompArch(0xC00000B7, SYSCALLS_GENERIC, _NR_GENERIC),
    "riscv64": SeccompArch(0xC00000F3, SYSCALLS_GENERIC, _NR_GENERIC),
}
_TIOCSTI = 0x5412
_CLONE_NAMESPACES = 0x7E020000  # NEWNS | NEWCGROUP | NEWUTS | NEWIPC | NEWUSER | NEWPID | NEWNET
_ALLOW, _KILL = 0x7FFF0000, 0x80000000
_EPERM, _ENOSYS = 0x00050000 | errno.EPERM, 0x00050000 | errno.ENOSYS


def _seccomp(filter_signals: bool, missing: list[str]) -> bool:
    machine = platform.machine()
    if machine not in SECCOMP_ARCHES:
        missing.append(f"seccomp (its filter is written for {', '.join(SECCOMP_ARCHES)}, not {machine})")
        return False
    prog = _filter(filter_signals, os.getpid(), machine)
    buf = ctypes.create_string_buffer(b"".join(struct.pack("<HBBI", *ins) for ins in prog))
    fprog = struct.pack("<HxxxxxxQ", len(prog), ctypes.addressof(buf))  # struct sock_fprog
    if _c().prctl(22, ctypes.c_ulong(2), ctypes.c_char_p(fprog), ctypes.c_ulong(0), ctypes.c_ulong(0)) != 0:
        missing.append(f"seccomp ({os.strerror(ctypes.get_errno())})")
        return False
    return True


def _filter(filter_signals: bool, pid: int, machine: str = "x86_64") -> list[tuple[int, int, int, int]]:
    """The BPF program for ``machine``'s table: (code, jump if true, jump if false, k) instructions."""
    arch = SECCOMP_ARCHES[machine]
    nr = arch.calls
    ld_nr, ld_arch = (0x20, 0, 0, 0), (0x20, 0, 0, 4)

    def ld_arg(i: int) -> tuple[int, int, int, int]:
        return (0x20, 0, 0, 16 + 8 * i)  # the low 32 bits of argument i (little-endian)

    ret = {"allow": (0x06, 0, 0, _ALLOW), "eperm": (0x06, 0, 0, _EPERM), "enosys": (0x06, 0, 0, _ENOSYS)}
    prog = [ld_arch, (0x15, 1, 0, arch.audit_arch), (0x06, 0, 0, _KILL), ld_nr]
    if machine == "x86_64":
        prog += [(0x35, 0, 1, 0x40000000), ret["eperm"]]  # x32 calls: another table, denied
    for denied in arch.denied.values():
        prog += [(0x15, 0, 1, denied), ret["eperm"]]
    prog += [(0x15, 0, 1, nr["clone3"]), ret["enosys"]]  # its flags are in memory: libc falls back to clone
    prog += [(0x15, 0, 3, nr["clone"]), ld_arg(0), (0x45, 0, 1, _CLONE_NAMESPACES), ret["eperm"], ld_nr]
    prog += [(0x15, 0, 3, nr["ioctl"]), ld_arg(1), (0x15, 0, 1, _TIOCSTI), ret["eperm"], ld_nr]
    if filter_signals:  # only itself (its pid) and its own group (0 or -pid): nothing outside the box
        for name, arg in (("kill", 0), ("tgkill", 0), ("rt_sigqueueinfo", 0), ("rt_tgsigqueueinfo", 0),
                          ("pidfd_open", 0)):
            prog += [(0x15, 0, 6, nr[name]), ld_arg(arg), (0x15, 3, 0, 0), (0x15, 2, 0, pid),
                     (0x15, 1, 0, (-pid) & 0xFFFFFFFF), ret["eperm"], ret["allow"]]
        prog += [(0x15, 0, 1, nr["tkill"]), ret["eperm"]]
    return [*prog, ret["allow"]]
