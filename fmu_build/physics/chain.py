"""Lumped torsional chain of Eq. 3-6: M phi'' + B phi' + K phi = tau.

DOF 0 is the bit inertia J1, DOF n-1 the top-drive rotor Jm. Element e (0..n-2) joins DOF e and e+1 with a
spring k_e [N m/rad] and a damper b_e [N m s/rad] in parallel (a Kelvin-Voigt element).
"""
from __future__ import annotations

import numpy as np

__all__ = ["chain_matrices", "natural_frequencies"]


def _tridiag(c):
    """Assemble the n x n matrix of n-1 two-node elements with coefficients c (Eq. 5-6)."""
    c = np.asarray(c, dtype=float)
    n = c.size + 1
    A = np.zeros((n, n))
    idx = np.arange(n - 1)
    A[idx, idx] += c
    A[idx + 1, idx + 1] += c
    A[idx, idx + 1] -= c
    A[idx + 1, idx] -= c
    return A


def chain_matrices(J, k, b):
    """Return (M, K, B) for inertias J [kg m2] (n), stiffnesses k [N m/rad] (n-1), dampings b [N m s/rad] (n-1)."""
    J = np.asarray(J, dtype=float)
    if len(k) != J.size - 1 or len(b) != J.size - 1:
        raise ValueError(f"chain needs n-1 = {J.size - 1} stiffnesses and dampings, got {len(k)} and {len(b)}")
    return np.diag(J), _tridiag(k), _tridiag(b)


def natural_frequencies(J, k):
    """Undamped natural frequencies [rad/s] of the free-free chain, ascending (the first is the rigid mode 0)."""
    M, K, _ = chain_matrices(J, k, np.zeros(len(k)))
    s = 1 / np.sqrt(np.diag(M))
    w2 = np.linalg.eigvalsh(K * s[:, None] * s[None, :])
    return np.sqrt(np.clip(w2, 0, None))
