"""The C build of the portable forward pass (``policies/_portable.c``) gives numpy's bits.

The kernel does the element-wise work of ``policies/arithmetic.py`` (the exact product's
rounding, exp, tanh) in one call each; without it (no compiler where clearance was
installed) numpy computes the same steps. Evidence recorded with one must audit clean with
the other, so every value is compared bit for bit, NaN payloads included, on inputs chosen
to reach every branch: zeros of both signs, subnormals, the clip bounds, infinities, NaN.
"""

from pathlib import Path

import numpy as np
import pytest

from clearance.policies import arithmetic

FIX = Path(__file__).resolve().parents[1] / "fixtures" / "checkpoints"

#: NaN and ±inf inputs make numpy warn (a NaN cast to int, an inf times 0 in the product): expected here.
pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")
needs_kernel = pytest.mark.skipif(arithmetic.KERNEL is None, reason="the C kernel is not built here (no compiler)")


def _can_compile() -> bool:
    import shutil
    import sysconfig

    include = Path(sysconfig.get_paths()["include"]) / "Python.h"
    compiler = (sysconfig.get_config_var("CC") or "cc").split()[0]
    return bool(shutil.which(compiler) or shutil.which("cc")) and include.is_file()


@pytest.mark.skipif(not _can_compile(), reason="no C compiler or Python headers: numpy computes the same bits")
def test_the_kernel_is_built_where_a_compiler_is():
    """`make` (pip install) compiles the kernel wherever it can, so the comparisons below are
    not skipped there: a build that silently failed would otherwise leave them unrun."""
    assert arithmetic.KERNEL is not None, "policies/_portable.c was not built: reinstall (make install)"


@pytest.fixture
def numpy_only(monkeypatch):
    """Run the body with the numpy code path (the kernel switched off), then restore it."""
    def run(fn, *args, **kwargs):
        with monkeypatch.context() as m:
            m.setattr(arithmetic, "KERNEL", None)
            return fn(*args, **kwargs)
    return run


def _awkward(rng, shape):
    """Values over the whole float64 range, with every special value a forward pass can meet."""
    x = rng.normal(0, 1, shape) * np.exp2(rng.integers(-1074, 1020, shape).astype(float) * rng.random(shape) ** 3)
    specials = np.array([0.0, -0.0, np.nan, -np.nan, np.inf, -np.inf, 5e-324, -5e-324, 2.2e-308, 708.0, -708.0,
                         709.0, 709.5, -745.0, 20.0, -20.0, 19.999999999999996, 1e-300, 1e300, 0.5, -0.5,
                         np.ldexp(1.0, -961), np.ldexp(1.0, -960), np.ldexp(0.75, -960)])
    flat = x.reshape(-1)
    idx = rng.choice(flat.size, size=min(flat.size, 4 * specials.size), replace=False)
    flat[idx] = np.resize(specials, idx.size)
    return x


def _same_bits(a, b):
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    assert a.shape == b.shape
    assert a.tobytes() == b.tobytes(), np.flatnonzero(a.view(np.uint64) != b.view(np.uint64))[:10]


@needs_kernel
@pytest.mark.parametrize("fn", [arithmetic.exp, arithmetic.tanh, arithmetic.sigmoid])
def test_transcendentals_have_numpys_bits(fn, numpy_only):
    rng = np.random.default_rng(11)
    for scale in (1e-3, 1.0, 30.0, 800.0):
        x = rng.normal(0, scale, 20_000)
        _same_bits(fn(x), numpy_only(fn, x))
    x = _awkward(rng, (5_000,))
    _same_bits(fn(x), numpy_only(fn, x))
    _same_bits(fn(x.reshape(50, 100)[:, ::3]), numpy_only(fn, x.reshape(50, 100)[:, ::3]))  # a strided view


@needs_kernel
@pytest.mark.parametrize("inner", [1, 7, 8, 300, 513])
def test_the_exact_products_rounding_has_numpys_bits(inner, numpy_only):
    rng = np.random.default_rng(inner)
    w = arithmetic.Weights(rng.normal(0, 1, (inner, 5)))
    rows = [_awkward(rng, (inner,)), np.zeros(inner), np.full(inner, -0.0), rng.normal(0, 1, inner) * 1e-310,
            rng.normal(0, 1, inner) * 1e-295, rng.normal(0, 1, inner)]
    rows[-1][rng.integers(inner)] = np.nan
    x = np.vstack(rows + [rng.normal(0, 10, (24, inner))])
    for nonnegative in (False, True):
        xin = np.abs(x) if nonnegative else x
        _same_bits(arithmetic.matmul(xin, w, nonnegative=nonnegative),
                   numpy_only(arithmetic.matmul, xin, w, nonnegative=nonnegative))
    scratch = x.copy()
    _same_bits(arithmetic.matmul(scratch, w, overwrite=True), numpy_only(arithmetic.matmul, x, w))
    _same_bits(arithmetic.matmul(x.astype(np.float32), w), numpy_only(arithmetic.matmul, x.astype(np.float32), w))


@needs_kernel
def test_every_fixture_networks_forward_pass_has_numpys_bits(numpy_only):
    """Each SB3 fixture read without unpickling (MLPs of every activation, the LSTM), loaded
    twice (a recurrent one keeps state), over three calls."""
    from clearance.domains import get_domain
    from clearance.policies.loader import load_controller_here

    def load(path):
        for d in (get_domain("lunar-lander"), get_domain("lunar-lander-discrete")):
            try:
                return load_controller_here(f"sb3:{path}", d).controller
            except Exception:  # noqa: BLE001 - a fixture of the other domain, or one refused on purpose
                continue
        return None

    obs = np.random.default_rng(3).normal(0, 2, (3, 64, 8)).astype(np.float32)
    compared = 0
    for path in sorted(FIX.glob("*.zip")):
        kernel, plain = load(path), load(path)
        if not hasattr(kernel, "set_forward"):
            continue
        for step in obs:
            _same_bits(kernel.act(step), numpy_only(plain.act, step))
        compared += 1
    assert compared >= 20
