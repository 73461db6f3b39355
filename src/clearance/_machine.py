"""The machine a campaign ran on, as the ledger records it (issue 25, item 6).

Evidence is bitwise reproducible across machines of one architecture (the forward pass's
arithmetic is portable; the physics is the same compiled binary), so an audit difference
between two hosts is normally forgery. When it is not — a library version differs, or
another architecture — the record says which, so a portability difference is never
mistaken for forgery. Imports only the standard library (numpy's and threadpoolctl's
introspection lazily).
"""

from __future__ import annotations

import os
import platform


def default_workers() -> int:
    """The cores this process may run on: the default number of worker processes."""
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith(("model name", "Model", "Hardware")):
                    return line.partition(":")[2].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def simd_level() -> str:
    """numpy's dispatch targets enabled here (NPY_DISABLE_CPU_FEATURES respected), highest last."""
    import importlib

    try:
        umath = importlib.import_module("numpy._core._multiarray_umath")
    except ImportError:  # pragma: no cover - numpy < 2
        umath = importlib.import_module("numpy.core._multiarray_umath")
    features = getattr(umath, "__cpu_features__", {})
    baseline = list(getattr(umath, "__cpu_baseline__", []))
    enabled = [t for t in getattr(umath, "__cpu_dispatch__", []) if features.get(t)]
    return " ".join(baseline[-1:] + enabled) or "baseline"


def blas() -> str:
    try:
        from threadpoolctl import threadpool_info

        found = [i for i in threadpool_info() if i.get("user_api") == "blas"]
        # numpy's own BLAS (the one its matmul calls) first, whatever else is loaded.
        info = next((i for i in found if "numpy" in str(i.get("filepath", ""))), found[0] if found else None)
    except Exception:  # noqa: BLE001 - threadpoolctl inspects native libraries
        info = None
    if not info:
        return "unknown BLAS"
    return f"{info.get('internal_api', '?')} {info.get('version', '?')} ({info.get('architecture', '?')})"


def library_versions() -> dict[str, str]:
    """The versions that shape a rollout's bits (read from package metadata, nothing imported),
    and this machine."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for name in ("numpy", "scipy", "gymnasium", "box2d"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            pass
    out["machine"] = machine_record()
    return out


def machine_record() -> str:
    """One line: CPU, architecture, numpy's SIMD targets, BLAS (its kernel set)."""
    return f"{cpu_model()}; {platform.machine()}; numpy SIMD {simd_level()}; {blas()}"
