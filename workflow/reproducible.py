"""Arithmetic whose every bit is the same on every x86-64 machine.

A generated run directory must not depend on the machine that wrote it:
fragmentation is chaotic, and a last-bit difference in one coordinate
becomes another outcome (docs/reproducibility.md). Three things on an
ordinary numerical path do depend on the machine, all measured here:

- BLAS: numpy hands ``@``, ``dot`` and ``linalg.norm`` of vectors to
  OpenBLAS, which picks its kernel by CPU at run time
  (``OPENBLAS_CORETYPE`` shows it); kernels with and without FMA round a
  reduction differently.
- libm: glibc picks FMA variants of ``exp``, ``log``, ``log1p``, ``pow``,
  ``sin``, ``cos``, ``atan``, ``asin`` by CPU (``GLIBC_TUNABLES=
  glibc.cpu.hwcaps=-AVX2,-FMA`` shows it); Python's ``x ** y`` and
  ``math.sin`` are these functions, and even ``x ** 2`` is ``pow(x, 2)``,
  which differs from ``x * x`` in 1 of 1,200 random cases.
- numpy's transcendental ufuncs, dispatched by CPU feature
  (``NPY_DISABLE_CPU_FEATURES``).

What does not depend on the machine: one IEEE operation (``+ - * /`` and
``sqrt``, correctly rounded by every SIMD unit; a numpy ufunc is one
operation per element, never fused), ``math.fsum`` (exact), comparisons,
integers and numpy's bit generators. Everything here is built from those
alone, in a fixed order. The functions are accurate to a few units in the
last place (tests/test_workflow_reproducible.py), which is all a scene's
derivation needs; their point is that they give those same bits
everywhere.
"""
import math

import numpy as np

# ln 2 in two parts (Cody and Waite): the high part has trailing zero bits,
# so that k * LN2_HI is exact for the exponents of doubles
LN2_HI = 6.93147180369123816490e-01
LN2_LO = 1.90821492927058770002e-10
SQRT_HALF = 0.70710678118654752440

# 1 / (2k + 1), k = 0..11: log(m) = 2 s sum s^(2k) / (2k + 1), |s| <= 0.172
_ATANH_SERIES = [1.0 / (2 * k + 1) for k in range(12)]
# 1 / k!, k = 0..17: exp(r) for |r| <= ln(2) / 2
_EXP_SERIES = [1.0 / math.factorial(k) for k in range(18)]


def _horner(coefficients, x):
    """sum c_k x^k, highest power first (a fixed order of operations)."""
    out = coefficients[-1] + 0.0 * x
    for c in reversed(coefficients[:-1]):
        out = out * x + c
    return out


# ------------------------------------------------------------------ sums
def total(values):
    """Exact sum of ``values``, rounded once (``math.fsum``)."""
    return math.fsum(np.asarray(values, dtype=float).ravel().tolist())


def weighted_sum(weights, vectors):
    """``sum_i w_i v_i`` for ``vectors`` (N, 3): each product rounded once,
    their sum exact (replaces ``weights @ vectors``, a BLAS call)."""
    w = np.asarray(weights, dtype=float)
    v = np.asarray(vectors, dtype=float)
    return np.array([total(w * v[:, k]) for k in range(v.shape[1])])


def dot(a, b):
    """Exact-sum dot product of two vectors."""
    return total(np.asarray(a, dtype=float) * np.asarray(b, dtype=float))


def norm(v):
    """Euclidean length of a vector."""
    return math.sqrt(dot(v, v))


def squared_norms(vectors):
    """Squared length of each row of ``vectors`` (N, 3), x, y, z in order."""
    v = np.asarray(vectors, dtype=float)
    return (v[:, 0] * v[:, 0] + v[:, 1] * v[:, 1]) + v[:, 2] * v[:, 2]


def row_norms(vectors):
    """Length of each row of ``vectors`` (N, 3)."""
    return np.sqrt(squared_norms(vectors))


def matvec(matrix, vector):
    """``matrix @ vector`` for a 3 x 3 matrix."""
    m = np.asarray(matrix, dtype=float)
    return np.array([dot(m[i], vector) for i in range(m.shape[0])])


def matmul(a, b):
    """``a @ b`` for small matrices (each entry an exact-sum dot)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return np.array([[dot(a[i], b[:, j]) for j in range(b.shape[1])]
                     for i in range(a.shape[0])])


def points_times(points, matrix):
    """``points @ matrix`` for points (N, 3) and a 3 x 3 matrix, each
    coordinate ``p_x M_x + p_y M_y + p_z M_z`` in that order (vectorised,
    no BLAS)."""
    p = np.asarray(points, dtype=float)
    m = np.asarray(matrix, dtype=float)
    return (p[:, 0:1] * m[0] + p[:, 1:2] * m[1]) + p[:, 2:3] * m[2]


# ------------------------------------------------------------------ powers
def square(x):
    return x * x


def cube(x):
    return x * x * x


def log(x):
    """Natural logarithm of ``x`` > 0 (scalar or array)."""
    arr = np.asarray(x, dtype=float)
    m, e = np.frexp(arr)                  # arr = m 2^e, m in [0.5, 1)
    low = m < SQRT_HALF
    m = np.where(low, 2.0 * m, m)         # m in [sqrt(1/2), sqrt(2))
    e = (e - low).astype(float)
    s = (m - 1.0) / (m + 1.0)
    log_m = 2.0 * s * _horner(_ATANH_SERIES, s * s)
    out = e * LN2_HI + (log_m + e * LN2_LO)
    return float(out) if out.ndim == 0 else out


def log1p(x):
    """``log(1 + x)``, accurate for small ``x`` too (x > -1)."""
    arr = np.asarray(x, dtype=float)
    u = 1.0 + arr
    # log(u) + (x - (u - 1)) / u: the rounding of 1 + x corrected
    out = np.where(u == 1.0, arr, log(u) + (arr - (u - 1.0)) / u)
    return float(out) if np.ndim(out) == 0 else out


def exp(x):
    """``e^x`` (scalar or array), for |x| < 700."""
    arr = np.asarray(x, dtype=float)
    k = np.rint(arr / (LN2_HI + LN2_LO))
    r = (arr - k * LN2_HI) - k * LN2_LO   # |r| <= ln(2) / 2
    out = np.ldexp(_horner(_EXP_SERIES, r), k.astype(int))
    return float(out) if out.ndim == 0 else out


def power(x, y):
    """``x ** y`` for x > 0: an integer ``y`` by repeated multiplication
    (exact for 2), any other as ``exp(y log x)``."""
    if float(y).is_integer() and abs(y) <= 8:
        n = int(abs(y))
        out = np.ones_like(np.asarray(x, dtype=float)) if n == 0 else x
        for _ in range(n - 1):
            out = out * x
        out = 1.0 / out if y < 0 else out
        return float(out) if np.ndim(out) == 0 else out
    return exp(y * log(x))


def cbrt(x):
    """Cube root of ``x`` > 0: ``exp(log x / 3)`` polished by one Newton
    step (fixed order)."""
    y = power(x, 1.0 / 3.0)
    return y - (y * y * y - x) / (3.0 * y * y)


# ------------------------------------------------------------------ angles
# sin r = sum (-1)^k r^(2k+1) / (2k+1)!, cos r = sum (-1)^k r^(2k) / (2k)!
_SIN_SERIES = [(-1) ** k / math.factorial(2 * k + 1) for k in range(10)]
_COS_SERIES = [(-1) ** k / math.factorial(2 * k) for k in range(10)]
_RADIANS_PER_DEGREE = math.pi / 180.0
# atan t = sum (-1)^k t^(2k+1) / (2k+1), for t^2 <= tan^2(pi/16) = 0.0396
_ATAN_SERIES = [(-1) ** k / (2 * k + 1) for k in range(12)]


def cos_sin_deg(angle_deg):
    """``(cos a, sin a)`` of an angle in degrees (scalar or array). The
    angle is reduced in degrees, exactly, to within 45 of a multiple of 90,
    so that multiples of 90 give exact 0 and +-1."""
    a = np.asarray(angle_deg, dtype=float)
    a = np.fmod(a, 360.0)                 # exact
    quadrant = np.rint(a / 90.0)
    rest = a - 90.0 * quadrant            # exact: |rest| <= 45
    r = rest * _RADIANS_PER_DEGREE
    r2 = r * r
    s = r * _horner(_SIN_SERIES, r2)
    c = _horner(_COS_SERIES, r2)
    q = quadrant.astype(int) % 4
    cos = np.choose(q, [c, -s, -c, s]) + 0.0   # + 0.0: no -0.0 in files
    sin = np.choose(q, [s, c, -s, -c]) + 0.0
    if cos.ndim == 0:
        return float(cos), float(sin)
    return cos, sin


def cos_deg(angle_deg):
    return cos_sin_deg(angle_deg)[0]


def sin_deg(angle_deg):
    return cos_sin_deg(angle_deg)[1]


def atan2_deg(y, x):
    """The angle of the point (x, y) in degrees, in (-180, 180]."""
    if x == 0.0 and y == 0.0:
        return 0.0
    ax, ay = abs(x), abs(y)
    t = min(ax, ay) / max(ax, ay)         # in [0, 1]
    # atan t = 2 atan(t / (1 + sqrt(1 + t^2))): twice, to t <= tan(pi/16)
    halvings = 0
    for _ in range(2):
        t = t / (1.0 + math.sqrt(1.0 + t * t))
        halvings += 1
    angle = (2 ** halvings) * t * _horner(_ATAN_SERIES, t * t) / _RADIANS_PER_DEGREE
    if ax == ay:
        angle = 45.0                      # exact on the diagonals
    if ay > ax:
        angle = 90.0 - angle
    if x < 0.0:
        angle = 180.0 - angle
    return -angle if y < 0.0 else angle


def asin_deg(x):
    """``asin x`` in degrees for x in [-1, 1]."""
    x = min(1.0, max(-1.0, float(x)))
    return atan2_deg(x, math.sqrt((1.0 - x) * (1.0 + x)))


def rotation_matrix_deg(angles_deg):
    """Rotation by ``(ax, ay, az)`` degrees about the fixed x, then y, then
    z axes: ``R = Rz Ry Rx`` (3 x 3)."""
    (cx, sx), (cy, sy), (cz, sz) = (cos_sin_deg(a) for a in angles_deg)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
    ry = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    return matmul(matmul(rz, ry), rx)


# ------------------------------------------------------------------ normals
def standard_normal(rng, shape):
    """Standard normal numbers from ``rng``'s uniform doubles by the
    Box-Muller transform, with this module's log and cos (numpy's own
    ``standard_normal`` calls libm in its tails)."""
    n = int(np.prod(shape))
    half = (n + 1) // 2
    u1 = 1.0 - rng.random(half)           # (0, 1]: log is finite
    u2 = rng.random(half)
    radius = np.sqrt(-2.0 * log(u1))
    cos, sin = cos_sin_deg(360.0 * u2)
    return np.concatenate([radius * cos, radius * sin])[:n].reshape(shape)
