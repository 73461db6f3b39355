"""The box's seccomp program, run on a classic-BPF interpreter for every architecture it is written
for: x86_64 (where the kernel also runs it: ``test_box.py``), aarch64 and riscv64 (the generic
syscall table), whose kernels this machine does not have. Each denied call is denied with EPERM,
an ordinary call allowed, another architecture's call killed, and the argument checks (clone's
namespace flags, TIOCSTI, signals outside the box) hold."""

import struct

import pytest

from clearance import _box

ALLOW, KILL = 0x7FFF0000, 0x80000000
EPERM, ENOSYS = 0x00050000 | 1, 0x00050000 | 38


def run_filter(prog, nr, arch, args=()):
    """What ``prog`` returns for one system call (``struct seccomp_data``: nr, arch, ip, args)."""
    padded = [a & 0xFFFFFFFFFFFFFFFF for a in args] + [0] * (6 - len(args))
    data = struct.pack("<iIQ6Q", nr, arch, 0, *padded)
    acc, pc = 0, 0
    for _ in range(10_000):
        code, jt, jf, k = prog[pc]
        if code == 0x20:  # BPF_LD | BPF_W | BPF_ABS
            (acc,) = struct.unpack_from("<I", data, k)
            pc += 1
        elif code in (0x15, 0x35, 0x45):  # BPF_JMP | JEQ / JGE / JSET, constant operand
            taken = acc == k if code == 0x15 else acc >= k if code == 0x35 else bool(acc & k)
            pc += 1 + (jt if taken else jf)
        elif code == 0x06:  # BPF_RET | BPF_K
            return k
        else:
            raise AssertionError(f"instruction {code:#x} at {pc} is not interpreted here")
    raise AssertionError("the program did not return")


@pytest.mark.parametrize("machine", sorted(_box.SECCOMP_ARCHES))
def test_each_denied_call_is_denied_and_an_ordinary_one_allowed(machine):
    arch = _box.SECCOMP_ARCHES[machine]
    prog = _box._filter(False, 4242, machine)
    for name, nr in arch.denied.items():
        assert run_filter(prog, nr, arch.audit_arch) == EPERM, name
    assert run_filter(prog, arch.calls["read"], arch.audit_arch) == ALLOW
    assert run_filter(prog, arch.calls["clone3"], arch.audit_arch) == ENOSYS  # libc falls back to clone
    other = next(a.audit_arch for m, a in _box.SECCOMP_ARCHES.items() if m != machine)
    assert run_filter(prog, arch.calls["read"], other) == KILL  # another table's numbers: killed


@pytest.mark.parametrize("machine", sorted(_box.SECCOMP_ARCHES))
def test_argument_checks_hold_on_every_architecture(machine):
    arch = _box.SECCOMP_ARCHES[machine]
    prog = _box._filter(True, 4242, machine)
    clone, a = arch.calls["clone"], arch.audit_arch
    assert run_filter(prog, clone, a, (0x003D0F00,)) == ALLOW  # a thread (CLONE_VM | CLONE_FS | …)
    for flag in (0x10000000, 0x20000000, 0x00020000):  # NEWUSER, NEWPID, NEWNS
        assert run_filter(prog, clone, a, (0x11 | flag,)) == EPERM
    assert run_filter(prog, arch.calls["ioctl"], a, (0, 0x5412)) == EPERM  # TIOCSTI
    assert run_filter(prog, arch.calls["ioctl"], a, (0, 0x5401)) == ALLOW  # TCGETS
    kill = arch.calls["kill"]
    assert run_filter(prog, kill, a, (4242, 9)) == ALLOW  # itself
    assert run_filter(prog, kill, a, (0, 9)) == ALLOW  # its own group
    assert run_filter(prog, kill, a, (-4242, 9)) == ALLOW
    assert run_filter(prog, kill, a, (4243, 9)) == EPERM  # anyone else
    assert run_filter(prog, arch.calls["tkill"], a, (4242, 9)) == EPERM


def test_the_generic_table_is_the_one_aarch64_and_riscv64_share():
    """Numbers checked against the kernel's include/uapi/asm-generic/unistd.h."""
    generic = _box.SECCOMP_ARCHES["aarch64"]
    assert _box.SECCOMP_ARCHES["riscv64"].denied == generic.denied
    assert (generic.denied["ptrace"], generic.denied["unshare"], generic.denied["mount"], generic.calls["clone"],
            generic.calls["kill"], generic.calls["read"]) == (117, 97, 40, 220, 129, 63)
    assert generic.audit_arch == 0xC00000B7 and _box.SECCOMP_ARCHES["riscv64"].audit_arch == 0xC00000F3
