"""The per-run part of an internal step of :class:`~fmu_build.physics.batch.BatchStepper` as scalar code,
compiled with numba when it is installed (``pip install drillsim[maps]``): the same statements as
``Stepper.step`` and the friction laws' ``solve``, run over the B columns in one compiled loop. Never imported by
the FMUs.

``internal_step`` does, for every run (column of z), everything of one internal step but the matrix product:
the PI mode, the bit speed at the end of the step without friction, and the friction step, writing the step's
friction-torque terms into z and the new friction torque into ``tr`` (in place).
"""
from __future__ import annotations

import math

__all__ = ["internal_step", "compiled"]


def _slip(a, g, tb, tc, f, cv, wth, guess):
    sgn = 1.0 if a > 0 else -1.0
    aa = abs(a)
    lo, hi = wth, max(aa, wth)
    if guess * sgn > 0:
        w = min(max(abs(guess), lo), hi)
    else:
        w = min(max(aa - g * (tc + f * aa), lo), hi)
    drop = tb - tc
    tol = 4 * 2.2e-16 * (aa + 1.0)
    for _ in range(100):
        e = drop * math.exp(-cv * w)
        F = w + g * (tc + e + f * w) - aa
        if abs(F) <= tol:
            return sgn * w, sgn * (tc + e + f * w)
        if F > 0:
            hi = w
        else:
            lo = w
        dF = 1 + g * (f - cv * e)
        w_new = w - F / dF if dF > 0 else 0.5 * (lo + hi)
        if not (lo < w_new < hi):
            w_new = 0.5 * (lo + hi)
        if hi - lo <= 1e-15 * max(1.0, hi):
            w = w_new
            break
        w = w_new
    return sgn * w, sgn * (tc + drop * math.exp(-cv * w) + f * w)


def _solve(a, g, tb, tc, f, cv, wth, eth, guess, karnopp):
    if karnopp:
        if abs(a) <= g * tb:
            return 0.0, a / g
        return _slip(a, g, tb, tc, f, cv, wth, guess)
    s_lin = (f * wth + tc + (tb - tc) * eth) / wth
    w_lin = a / (1 + g * s_lin)
    if abs(w_lin) < wth:
        return w_lin, s_lin * w_lin
    return _slip(a, g, tb, tc, f, cv, wth, guess)


def internal_step(Z, r0, r1, d0, d1, kp, w_ref, v_max, idx, tr, tb, tc, f, cv, wth, eth, trap, karnopp, sat):
    """Everything of one internal step but the matrix product, for every run (column of Z): the PI mode (its
    voltage at the limit goes into z's v_td input), the bit speed without friction, the friction step. ``d0``,
    ``d1``: (gamma_f, gamma_r) at the bit speed of the PI's linear and saturated mode; ``idx``: positions in z of
    (w_td, x_pi, w_bit, tau_a, tau_b, v_td). Returns how many runs are saturated (marked in ``sat``)."""
    itd, ipi, iw, ja, jb, jv = idx[0], idx[1], idx[2], idx[3], idx[4], idx[5]
    nz = Z.shape[0]
    n_sat = 0
    for j in range(Z.shape[1]):
        v = kp * (w_ref[j] - Z[itd, j]) + Z[ipi, j]
        mode = 1.0 if v > v_max[j] else (-1.0 if v < -v_max[j] else 0.0)
        sat[j] = mode != 0.0
        Z[jv, j] = mode * v_max[j]
        Z[ja, j] = 0.0
        Z[jb, j] = 0.0
        row = r1 if sat[j] else r0
        gf, gr = (d1[0], d1[1]) if sat[j] else (d0[0], d0[1])
        n_sat += sat[j]
        a = 0.0
        for i in range(nz):
            a += row[i] * Z[i, j]
        w, t0 = Z[iw, j], tr[j]
        if trap and (w > wth[j] or w < -wth[j]):
            w1, tr1 = _solve(a - (gf - gr) * t0, gr, tb[j], tc[j], f[j], cv[j], wth[j], eth[j], w, karnopp)
            if (w1 > wth[j] and w > 0) or (w1 < -wth[j] and w < 0):
                Z[ja, j], Z[jb, j], tr[j] = t0, t0 - tr1, tr1
                continue
        _, t1 = _solve(a, gf, tb[j], tc[j], f[j], cv[j], wth[j], eth[j], w, karnopp)
        Z[ja, j], tr[j] = t1, t1
    return n_sat


_COMPILED = []


def compiled():
    """``internal_step`` compiled by numba (cached on disk), or None without numba. The helpers are compiled
    first and bound to this module's names, which numba resolves when it compiles ``friction_step``."""
    global _slip, _solve
    if not _COMPILED:
        try:
            import numba
        except ImportError:
            _COMPILED.append(None)
            return None
        jit = numba.njit(cache=True, nogil=True)
        _slip = jit(_slip)
        _solve = jit(_solve)
        _COMPILED.append(jit(internal_step))
    return _COMPILED[0]
