"""Bit-speed estimate from surface measurements: a steady-state Kalman filter on the linear chain model.

Model (the rig's own linear part, ``integrator.LinearRig`` without the top-drive motor): the chain driven at the
top by the measured motor torque tau_td [N m] (the top-drive bearing damping is in the model), with the unknown
torque on the bit (bit-rock friction, and the J1 motor when on) as a random-walk state d [N m]:

    x_{k+1} = Phi x_k + Gamma_tau tau_td,k + gamma_f d_k + w_k,     d_{k+1} = d_k + w_d,k
    y_k = [phi_td, w_td]_k + v_k                                   (top-drive encoder angle and speed)

discretized exactly over the communication step h (zero-order hold of tau_td). States that the top-drive
torque input leaves constant (the motor current) are dropped. The filter gain L is the steady-state gain of the
discrete algebraic Riccati equation with process noise q_d [N m]^2 per step on d, ``q_x`` on the speeds, and
measurement noise r_phi [rad]^2 and r_w [(rad/s)]^2. The estimate at t_k uses the measurement at t_k:

    x^_k|k = x^_k|k-1 + L (y_k - C x^_k|k-1),    x^_k+1|k = Phi_a x^_k|k + Gamma_a tau_td,k

and ``w_bit_hat`` is the bit-speed component of x^_k|k.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import solve_discrete_are

from .integrator import U_TAU_TD, LinearRig

__all__ = ["BitSpeedObserver"]


class BitSpeedObserver:
    """See the module docstring. ``p``: the rig parameters the model is built from (the observer's n may
    differ from the plant's: ``n_obs``); ``h`` [s] the sample time."""

    def __init__(self, p, h, n_obs=None, q_d=1e-2, q_x=1e-8, r_phi=1e-8, r_w=1e-6):
        if not h > 0:
            raise ValueError(f"observer sample time must be > 0 s, got {h!r}")
        if n_obs is not None and n_obs != p.n:
            p = p.with_(n=int(n_obs), J_elements=None, k_elements=None, b_elements=None,
                        b_element=_series(p.dampings()) * (int(n_obs) - 1))
        self.h = float(h)
        sys = LinearRig(p.with_(bm_model="ideal") if p.bm_model == "ideal" else p, with_pi=False, td_motor=False)
        Phi, Gam, gf, _ = sys.discretize(self.h)
        keep = [i for i in range(sys.nx) if i != sys.ii_td and not (i == sys.ii_bm and p.bm_model != "dc")]
        nk = len(keep)
        A = np.zeros((nk + 1, nk + 1))
        A[:nk, :nk] = Phi[np.ix_(keep, keep)]
        A[:nk, nk] = gf[keep]
        A[nk, nk] = 1.0
        B = np.zeros(nk + 1)
        B[:nk] = Gam[keep, U_TAU_TD]
        C = np.zeros((2, nk + 1))
        C[0, keep.index(sys.n - 1)] = 1.0          # phi_td
        C[1, keep.index(sys.iw_td)] = 1.0          # w_td
        Q = np.zeros((nk + 1, nk + 1))
        for i in range(sys.n):
            Q[keep.index(sys.n + i), keep.index(sys.n + i)] = q_x
        Q[nk, nk] = q_d
        R = np.diag([r_phi, r_w])
        P = solve_discrete_are(A.T, C.T, Q, R)
        self.L = P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
        self.A, self.B, self.C = A, B, C
        self.i_wbit = keep.index(sys.iw_bit)
        self.nz = nk + 1
        self.z = np.zeros(self.nz)               # prediction x^_k|k-1 (the rig starts at rest)
        self.p = p

    def _correct(self, phi_td, w_td):
        return self.z + self.L @ (np.array([phi_td, w_td]) - self.C @ self.z)

    def peek(self, phi_td, w_td):
        """Bit-speed estimate [rad/s] at this point, from the measured top-drive angle [rad] and speed [rad/s]."""
        return float(self._correct(phi_td, w_td)[self.i_wbit])

    def update(self, phi_td, w_td, tau_td):
        """Take the measurements at t_k and the torque tau_td [N m] held over the next step; predict t_k+1."""
        zc = self._correct(phi_td, w_td)
        self.z = self.A @ zc + self.B * tau_td
        return float(zc[self.i_wbit])

    def get_state(self):
        return [float(v) for v in self.z]

    def set_state(self, s):
        self.z = np.array(s, dtype=float)


def _series(b):
    """Damping of elements in series [N m s/rad] (like springs in series)."""
    return 1.0 / sum(1.0 / x for x in b)
