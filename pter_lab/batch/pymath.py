"""Python's ``math.hypot`` on arrays and in compiled kernels, bit for bit.

The scalar core measures lengths with ``math.hypot``, which in CPython (3.10+) is its own
algorithm (``vector_norm``: lossless scaling by a power of two, Dekker's exact squares,
compensated sums, one correction of the root), not the C library's ``hypot`` that numpy and
numba call; the two disagree in the last bit for ~0.6 % of arguments. One ulp of a distance
is enough to move a trial whose closed loop amplifies round-off (docs/studies.md, "Same numbers
on both engines"), so the batch engine measures with these instead; and with :func:`sin`,
:func:`cos`, :func:`tanh`, :func:`atan2`, the C library's, where numpy's own SIMD versions may
differ.
"""

from __future__ import annotations

import math

import numpy as np

from pter_lab.batch import compiled_step

_DBL_MIN = 2.2250738585072014e-308
_SPLIT = 134217729.0  # Veltkamp's 2**27 + 1
_python_hypot = np.frompyfunc(math.hypot, 2, 1)


def _dekker_square(x):
    """x·x as an exact sum hi + lo (Dekker's split and product, as CPython's ``dl_mul``), of a
    float or elementwise of an array."""
    t = x * _SPLIT
    hi = t - (t - x)
    lo = x - hi
    p = hi * hi
    q = hi * lo + lo * hi
    z = p + q
    return z, p - z + q + lo * lo


def hypot_array(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Python's ``math.hypot`` elementwise (x, y: (N,) or broadcasting), bit for bit: a compiled
    loop of :func:`hypot` when the kernels are on, else :func:`hypot_numpy`."""
    return _apply(hypot_members, hypot_numpy, x, y)


def _apply(loop, numpy_fn, *args):
    """``loop(*args, out)`` (compiled, elementwise) when the kernels are on and the arguments
    are (N,) arrays of one shape, else ``numpy_fn(*args)``."""
    args = tuple(np.asarray(a, dtype=float) for a in args)
    if compiled_step.enabled() and all(a.ndim == 1 and a.shape == args[0].shape for a in args):
        out = np.empty(args[0].shape)
        loop(*args, out)
        return out
    return numpy_fn(*args)


def hypot_numpy(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Python's ``math.hypot`` elementwise, bit for bit: CPython's (3.11) algorithm on arrays —
    scale by the power of two of the larger magnitude, exact squares, compensated sum, one
    correction of the square root — and Python's own ``math.hypot`` for the rare arguments
    outside the normal range (zero, subnormal, huge, inf, NaN). Tested against ``math.hypot``."""
    ax, ay = np.abs(x), np.abs(y)
    mx = np.maximum(ax, ay)
    with np.errstate(all="ignore"):
        scale = np.ldexp(1.0, -np.frexp(mx)[1])
        h = _scaled_norm(ax, ay, scale)
        out = h / scale
    odd = ~((mx >= 2.0**-1022) & (mx <= 1e300))
    if odd.any():
        i = np.flatnonzero(odd)
        with np.errstate(all="ignore"):
            out[i] = _python_hypot(x[i], y[i]).astype(float)
    return out


def _scaled_norm(ax, ay, scale):
    """The core of CPython's ``vector_norm`` for two magnitudes ax, ay ≥ 0 and the power of two
    ``scale`` that brings the larger into [0.5, 1): exact squares, compensated sum, the root and
    its one correction; returns the norm times ``scale``. Floats or arrays elementwise."""
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    for v in (ax, ay):
        z, lo = _dekker_square(v * scale)
        s = csum + z
        frac2 = frac2 + ((csum - s) + z)
        frac1 = frac1 + lo
        csum = s
    h = np.sqrt(csum - 1.0 + (frac1 + frac2))
    z, lo = _dekker_square(h)
    s = csum - z
    frac2 = frac2 + ((csum - s) - z)
    frac1 = frac1 - lo
    csum = s
    return h + (csum - 1.0 + (frac1 + frac2)) / (2.0 * h)


_scaled_norm_compiled = compiled_step.inlined(_scaled_norm, _dekker_square=compiled_step.inlined(_dekker_square))


@compiled_step.inlined
def _norm(ax, ay, mx):
    """CPython's ``vector_norm`` of two finite magnitudes ≥ 0 whose larger is mx > 0."""
    fac = 1.0
    _, e = math.frexp(mx)
    if e < -1023:  # ldexp(1, -e) would overflow: subnormals to normals first (exact), as CPython
        ax, ay, mx, fac = ax / _DBL_MIN, ay / _DBL_MIN, mx / _DBL_MIN, _DBL_MIN
        _, e = math.frexp(mx)
    scale = math.ldexp(1.0, -e)
    h = _scaled_norm_compiled(ax, ay, scale)
    return fac * (h / scale)


@compiled_step.inlined
def hypot(x, y):
    """Python's ``math.hypot(x, y)``, bit for bit (zeros, subnormals, huge, inf and NaN too)."""
    ax, ay = abs(x), abs(y)
    if math.isinf(ax) or math.isinf(ay):
        return math.inf
    if ax != ax or ay != ay:
        return math.nan
    mx = ax if ax > ay else ay
    if mx == 0.0:
        return mx
    return _norm(ax, ay, mx)


@compiled_step.kernel
def hypot_members(x, y, out):
    """out[i] = math.hypot(x[i], y[i]) for every member."""
    for i in range(len(x)):
        out[i] = hypot(x[i], y[i])


def _libm_loop(fn):
    """An elementwise compiled loop of one of ``math``'s functions: the C library's, as CPython's
    ``math`` calls it (numpy's own SIMD versions may differ in the last bit: its ``tanh`` does
    for ~27 % of arguments here, and on CPUs with AVX-512 its ``exp``, ``log``, ``sin`` and ``cos``
    may too)."""

    def loop(x, out):
        for i in range(x.shape[0]):
            out[i] = fn(x[i])

    return loop


_sin_loop = compiled_step.kernel(_libm_loop(math.sin))
_cos_loop = compiled_step.kernel(_libm_loop(math.cos))
_tanh_loop = compiled_step.kernel(_libm_loop(math.tanh))


@compiled_step.kernel
def _atan2_loop(y, x, out):
    for i in range(x.shape[0]):
        out[i] = math.atan2(y[i], x[i])


def _python_elementwise(fn, nin: int):
    """Python's own ``fn`` of ``nin`` arguments element by element, as float arrays (the numpy
    engine's exact fallback where numpy's version may round differently)."""
    ufunc = np.frompyfunc(fn, nin, 1)
    return lambda *args: ufunc(*args).astype(float)


_atan2_numpy = _python_elementwise(math.atan2, 2)
_tanh_numpy = _python_elementwise(math.tanh, 1)


def atan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``math.atan2`` elementwise (rad; (N,) or broadcasting): compiled when the kernels are on,
    else Python's own per element — never numpy's ``arctan2``, which differs from it in the last
    bit for ~8 % of arguments on some CPUs."""
    return _apply(_atan2_loop, _atan2_numpy, y, x)


def sin(x: np.ndarray) -> np.ndarray:
    """``math.sin`` elementwise (x: (N,) rad): compiled when the kernels are on, else ``np.sin``."""
    return _apply(_sin_loop, np.sin, x)


def cos(x: np.ndarray) -> np.ndarray:
    """``math.cos`` elementwise (x: (N,) rad): compiled when the kernels are on, else ``np.cos``."""
    return _apply(_cos_loop, np.cos, x)


def tanh(x: np.ndarray) -> np.ndarray:
    """``math.tanh`` elementwise (x: (N,)): compiled when the kernels are on, else Python's own
    per element (numpy's ``tanh`` differs from it for ~27 % of arguments on this project's
    machine; one call a step, in the ``force`` law)."""
    return _apply(_tanh_loop, _tanh_numpy, x)
