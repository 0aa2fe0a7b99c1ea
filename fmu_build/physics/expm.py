"""The matrix exponential with numpy alone, so that an FMU starts without importing ``scipy.linalg`` (0.2 s of a
cold start: most of DrillingRig's instantiation time).

Scaling and squaring with the diagonal [13/13] Padé approximant, with the choice of the scaling of A. H. Al-Mohy
and N. J. Higham, "A new scaling and squaring algorithm for the matrix exponential", SIAM J. Matrix Anal. Appl.
31(3), 2009 (Algorithm 5.1, the degree-13 branch): the scaling 2^-s comes from the norms of powers of A (not
from ||A|| alone, which over-scales the integrator's very non-normal matrices and costs accuracy), plus the
paper's correction ell for the approximant's backward error. The 1-norms are computed exactly (our matrices
have some thirty rows). The matrix is balanced first (D^-1 A D, D a diagonal of powers of 2, so exactly): the
integrator's matrices mix angles, speeds, currents and inputs whose scales differ by up to 1e8, and balancing
cuts their norm ~50-fold, hence ~6 fewer squarings. Against a 50-digit reference (mpmath) on the integrator's
matrix at h = 1 ms this is within 3.3e-12 of the largest entry, scipy.linalg.expm within 4.6e-12 (without the
balancing 3.9e-10); the two agree to 6e-12 there, to 1e-13 on well-conditioned matrices (tests/test_physics.py).
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["expm"]

# Coefficients b_0..b_13 of the [13/13] Padé approximant of exp: p(x) = sum b_k x^k, q(x) = p(-x)
_B = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0, 129060195264000.0,
      10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0)
_THETA_13 = 5.371920351148152
# 1/|c_27|: the leading coefficient of the degree-13 approximant's backward-error series (Al-Mohy & Higham 2009)
_C27_RECIP = 113250775606021113483283660800000000.0


def _norm1(a):
    return float(np.max(np.sum(np.abs(a), axis=0))) if a.size else 0.0


def _ell(a, norm_a):
    """The paper's extra squarings for degree 13: from the 1-norm of |a|^27 against the unit round-off."""
    if norm_a == 0.0:
        return 0
    v = np.ones(a.shape[0])
    aa = np.abs(a)
    for _ in range(27):
        v = v @ aa                       # 1-norm of a non-negative matrix power: the largest column sum
    alpha = float(np.max(v)) / (norm_a * _C27_RECIP)
    if alpha == 0.0:
        return 0
    return max(0, math.ceil(math.log2(alpha / 2.0 ** -53) / 26))


def _balance(a):
    """(D^-1 a D, diagonal of D): D of powers of 2 (exact) that make each row's and column's off-diagonal 1-norm
    comparable (Parlett & Reinsch's balancing, 1969, all indices of a sweep at once; a few sweeps here)."""
    a = a.copy()
    d = np.ones(a.shape[0])
    for _ in range(100):
        m = np.abs(a)
        diag = np.abs(np.diagonal(a))
        c, r = m.sum(axis=0) - diag, m.sum(axis=1) - diag
        f = np.ones_like(d)
        both = (c > 0) & (r > 0)
        f[both] = 2.0 ** np.round(np.log2(r[both] / c[both]) / 2)    # column * f, row / f: both near sqrt(c r)
        f[~((f != 1.0) & (c * f + r / f < 0.95 * (c + r)))] = 1.0     # only where it helps
        if np.all(f == 1.0):
            break
        a *= f[None, :] / f[:, None]
        d *= f
    return a, d


def expm(a) -> np.ndarray:
    """exp(a) of a square real matrix; all NaN when a has a non-finite entry or exp(a) overflows (as scipy's
    gives NaN there: the integrator's outputs then turn NaN, which the master reports by name)."""
    a = np.asarray(a, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise ValueError(f"expm needs a square matrix, got shape {a.shape}")
    nan = np.full(a.shape, math.nan)
    if not np.all(np.isfinite(a)):
        return nan
    with np.errstate(over="ignore", invalid="ignore"):
        a, d = _balance(a)
        a2 = a @ a
        a4 = a2 @ a2
        a6 = a4 @ a2
        eta = min(max(_norm1(a4) ** (1 / 4), _norm1(a6) ** (1 / 6), _norm1(a4 @ a4) ** (1 / 8)),
                  max(_norm1(a4 @ a4) ** (1 / 8), _norm1(a4 @ a6) ** (1 / 10)))
        if not math.isfinite(eta):
            return nan
        s = max(0, math.ceil(math.log2(eta / _THETA_13))) if eta > 0 else 0
        s += _ell(a * 2.0 ** -s, _norm1(a) * 2.0 ** -s)
        if s:
            a, a2, a4, a6 = (x * 2.0 ** (-k * s) for x, k in ((a, 1), (a2, 2), (a4, 4), (a6, 6)))
        r = _pade13(a, a2, a4, a6)
        for _ in range(s):
            r = r @ r
        return r * d[:, None] / d[None, :]               # exp(D B D^-1) = D exp(B) D^-1


def _pade13(a, a2, a4, a6):
    """The [13/13] Padé approximant of exp(a), from a's even powers."""
    b = _B
    eye = np.eye(a.shape[0])
    u = a @ (a6 @ (b[13] * a6 + b[11] * a4 + b[9] * a2) + b[7] * a6 + b[5] * a4 + b[3] * a2 + b[1] * eye)
    v = a6 @ (b[12] * a6 + b[10] * a4 + b[8] * a2) + b[6] * a6 + b[4] * a4 + b[2] * a2 + b[0] * eye
    return np.linalg.solve(v - u, v + u)
