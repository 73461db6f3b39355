/* The portable-1 forward pass's element-wise work in one call each (policies/arithmetic.py).
 *
 * Every function here computes, operation for operation, what arithmetic.py's numpy code
 * computes: the same IEEE basic operations (+, -, *, /, rint, frexp, ldexp, copysign) in the
 * same order, each correctly rounded, so the bits are the same whatever the compiler
 * vectorizes. Built with -ffp-contract=off (no fused multiply-add) and without fast-math
 * (no reassociation): the two ways a compiler could change a result. numpy's NaN rules are
 * kept where they matter (maximum/minimum propagate NaN). The constants (the 2^(j/64) table,
 * the Cody-Waite split of ln2/64, the Taylor coefficients) come from arithmetic.py through
 * set_constants, so there is one source of each. Without this module (no compiler where
 * clearance was installed) arithmetic.py computes the same bits in numpy, slower.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

static double table[64];
static double inv_step, hi_step, lo_step;
static double coeff[6];
static int configured = 0;

/* numpy's maximum(a, b) and minimum(a, b): NaN in a propagates. */
static inline double np_max(double a, double b) { return (a >= b || isnan(a)) ? a : b; }
static inline double np_min(double a, double b) { return (a <= b || isnan(a)) ? a : b; }

/* arithmetic._exp: x = n ln2/64 + r (Cody-Waite), e^r by Horner's rule, times 2^(j/64) and 2^q. */
static inline double exp_reduced(double x)
{
    double n = rint(x * inv_step);
    double r = x - n * hi_step;
    r = r - n * lo_step;
    double p = r * coeff[0];
    for (int i = 1; i < 5; i++) {
        p = p + coeff[i];
        p = p * r;
    }
    p = p + coeff[5];
    int k = isnan(n) ? 0 : (int)n;  /* NaN stays NaN below; (int)NaN would be undefined */
    p = p * table[k & 63];
    return ldexp(p, k >> 6);  /* >> of a negative int: arithmetic on every compiler we build with, as numpy's */
}

static int get(PyObject *obj, Py_buffer *view, int writable)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0)
        return -1;
    if (view->format == NULL || strcmp(view->format, "d") != 0 || view->itemsize != 8) {
        PyBuffer_Release(view);
        PyErr_SetString(PyExc_TypeError, "expected a C-contiguous float64 array");
        return -1;
    }
    return 0;
}

static PyObject *set_constants(PyObject *self, PyObject *args)
{
    PyObject *tab, *co;
    Py_buffer tv, cv;
    if (!PyArg_ParseTuple(args, "OdddO", &tab, &inv_step, &hi_step, &lo_step, &co))
        return NULL;
    if (get(tab, &tv, 0) < 0)
        return NULL;
    if (get(co, &cv, 0) < 0) {
        PyBuffer_Release(&tv);
        return NULL;
    }
    int ok = tv.len == 64 * 8 && cv.len == 6 * 8;
    if (ok) {
        memcpy(table, tv.buf, sizeof table);
        memcpy(coeff, cv.buf, sizeof coeff);
        configured = 1;
    }
    PyBuffer_Release(&tv);
    PyBuffer_Release(&cv);
    if (!ok) {
        PyErr_SetString(PyExc_ValueError, "expected 64 table entries and 6 coefficients");
        return NULL;
    }
    Py_RETURN_NONE;
}

/* Element-wise over x into out (the same size; out may be x). */
typedef double (*unary)(double);

static double exp_clipped(double x) { return exp_reduced(np_min(np_max(x, -708.0), 709.0)); }

static double tanh_portable(double x)
{
    double t = np_min(fabs(x), 20.0);
    t = exp_reduced(t * -2.0);
    double out = (1.0 - t) / (t + 1.0);
    return copysign(out, x);
}

static PyObject *elementwise(PyObject *args, unary f)
{
    PyObject *xo, *oo;
    Py_buffer xv, ov;
    if (!configured) {
        PyErr_SetString(PyExc_RuntimeError, "set_constants first");
        return NULL;
    }
    if (!PyArg_ParseTuple(args, "OO", &xo, &oo))
        return NULL;
    if (get(xo, &xv, 0) < 0)
        return NULL;
    if (get(oo, &ov, 1) < 0) {
        PyBuffer_Release(&xv);
        return NULL;
    }
    if (xv.len != ov.len) {
        PyBuffer_Release(&xv);
        PyBuffer_Release(&ov);
        PyErr_SetString(PyExc_ValueError, "expected arrays of one size");
        return NULL;
    }
    const double *x = xv.buf;
    double *out = ov.buf;
    Py_ssize_t n = xv.len / 8;
    for (Py_ssize_t i = 0; i < n; i++)
        out[i] = f(x[i]);
    PyBuffer_Release(&xv);
    PyBuffer_Release(&ov);
    Py_RETURN_NONE;
}

static PyObject *exp_into(PyObject *self, PyObject *args) { return elementwise(args, exp_clipped); }
static PyObject *tanh_into(PyObject *self, PyObject *args) { return elementwise(args, tanh_portable); }

/* arithmetic.matmul's rounding, in place: each row of x (rows, cols) onto the grid of its own
 * power-of-two scale, 2^(e - bits) with |row| < 2^e, as (v + c) - c, c = 1.5 * 2^(52 - bits) * grid. */
static PyObject *round_rows(PyObject *self, PyObject *args)
{
    PyObject *xo;
    Py_ssize_t rows, cols;
    int bits;
    Py_buffer xv;
    if (!PyArg_ParseTuple(args, "Onni", &xo, &rows, &cols, &bits))
        return NULL;
    if (get(xo, &xv, 1) < 0)
        return NULL;
    if (rows < 0 || cols < 1 || xv.len != rows * cols * 8) {
        PyBuffer_Release(&xv);
        PyErr_SetString(PyExc_ValueError, "expected rows * cols float64 values");
        return NULL;
    }
    double *x = xv.buf;
    for (Py_ssize_t i = 0; i < rows; i++) {
        double *row = x + i * cols;
        /* The row's largest |v| matters only by its exponent, which no order of comparisons
         * changes (so the compiler may vectorize this); a NaN anywhere makes numpy's max NaN. */
        double acc[8] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};  /* 8 chains: no wait on one max's latency */
        int nan = 0;
        Py_ssize_t j = 0;
        for (; j + 8 <= cols; j += 8)
            for (int l = 0; l < 8; l++) {
                double a = fabs(row[j + l]);
                acc[l] = a > acc[l] ? a : acc[l];
                nan |= a != a;
            }
        for (; j < cols; j++) {
            double a = fabs(row[j]);
            acc[0] = a > acc[0] ? a : acc[0];
            nan |= a != a;
        }
        double m = acc[0];
        for (int l = 1; l < 8; l++)
            m = acc[l] > m ? acc[l] : m;
        int e = 0;  /* numpy's frexp: 0 for 0, inf and NaN */
        if (!nan && isfinite(m) && m != 0.0)
            frexp(m, &e);
        double c = ldexp(1.5, (e > -960 ? e : -960) + 52 - bits);
        for (Py_ssize_t j = 0; j < cols; j++) {
            double v = row[j] + c;
            row[j] = v - c;
        }
    }
    PyBuffer_Release(&xv);
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"set_constants", set_constants, METH_VARARGS, "set_constants(table, inv, hi, lo, coefficients)"},
    {"exp_into", exp_into, METH_VARARGS, "exp_into(x, out): arithmetic.exp, element-wise"},
    {"tanh_into", tanh_into, METH_VARARGS, "tanh_into(x, out): arithmetic.tanh, element-wise"},
    {"round_rows", round_rows, METH_VARARGS, "round_rows(x, rows, cols, bits): matmul's rounding, in place"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_portable", NULL, -1, methods};

PyMODINIT_FUNC PyInit__portable(void) { return PyModule_Create(&module); }
