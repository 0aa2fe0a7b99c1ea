"""Bit-speed estimate from surface measurements: a steady-state Kalman filter on the linear chain model.

Model (the rig's own linear part, ``integrator.LinearRig`` without the top-drive motor): the chain driven at the
top by the measured motor torque tau_td [N m] (the top-drive bearing damping is in the model), with the unknown
torque on the bit (bit-rock friction, and the J1 motor when on) as a random-walk state d [N m]:

    x_{k+1} = Phi x_k + Gamma_tau tau_td,k + gamma_f d_k + w_k,     d_{k+1} = d_k + w_d,k
    y_k = [phi_td, w_td]_k + v_k                                   (top-drive encoder angle and speed)

discretized exactly over the communication step h (zero-order hold of tau_td). States that the top-drive
torque input leaves constant (the motor current) are dropped. The filter gain L is the steady-state gain of the
discrete algebraic Riccati equation with process noise q_d [N m]^2 per step on d (default
(Q_D_FRACTION tau_brk)^2), ``q_x`` on the speeds, and
measurement noise r_phi [rad]^2 and r_w [(rad/s)]^2, and r_tau [N m]^2 of noise on the measured torque
(process noise r_tau Gamma Gamma^T) (the process noises are given per 10 ms and scale with
the step; the filter is redesigned, and cached, for each step a host uses). The estimate at t_k uses the measurement at t_k:

    x^_k|k = x^_k|k-1 + L (y_k - C x^_k|k-1),    x^_k+1|k = Phi_a x^_k|k + Gamma_a tau_td,k

and ``w_bit_hat`` is the bit-speed component of x^_k|k.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import solve_discrete_are

from .integrator import U_TAU_TD, LinearRig

__all__ = ["BitSpeedObserver", "NoisySurface", "Q_D_FRACTION"]

Q_D_FRACTION = 0.023    # 1: the bit torque's random-walk step (per 10 ms) as a share of the breakaway torque


class BitSpeedObserver:
    """See the module docstring. ``p``: the rig parameters the model is built from (the observer's n may
    differ from the plant's: ``n_obs``); ``h`` [s] the sample time."""

    def __init__(self, p, h, n_obs=None, q_d=None, q_x=1e-8, r_phi=1e-8, r_w=1e-6, r_tau=0.0):
        if not h > 0:
            raise ValueError(f"observer sample time must be > 0 s, got {h!r}")
        if n_obs is not None and n_obs != p.n:
            p = p.with_(n=int(n_obs), J_elements=None, k_elements=None, b_elements=None,
                        b_element=_series(p.dampings()) * (int(n_obs) - 1))
        if q_d is None:                          # 2.3 % of the breakaway torque per 10 ms: 1e-2 N2 m2 on the paper rig
            q_d = (Q_D_FRACTION * p.tau_brk) ** 2
        self.p, self.noise, self.r_tau = p, (q_d, q_x, r_phi, r_w), float(r_tau)
        self.sys = LinearRig(p, with_pi=False, td_motor=False)
        s = self.sys
        self.keep = [i for i in range(s.nx) if i != s.ii_td and not (i == s.ii_bm and p.bm_model != "dc")]
        self.i_wbit = self.keep.index(s.iw_bit)
        self.nz = len(self.keep) + 1
        self._designs = {}
        self.h = float(h)
        self.A, self.B, self.C, self.L = self.design(self.h)
        self.z = np.zeros(self.nz)               # prediction x^_k|k-1 (the rig starts at rest)

    def design(self, h):
        """(A, B, C, L) of the filter for sample time h [s] (cached: a host may change the step)."""
        d = self._designs.get(h)
        if d is not None:
            return d
        s, keep, (q_d, q_x, r_phi, r_w) = self.sys, self.keep, self.noise
        Phi, Gam, gf, _ = s.discretize(h)
        nk = len(keep)
        A = np.zeros((nk + 1, nk + 1))
        A[:nk, :nk] = Phi[np.ix_(keep, keep)]
        A[:nk, nk] = gf[keep]
        A[nk, nk] = 1.0
        B = np.zeros(nk + 1)
        B[:nk] = Gam[keep, U_TAU_TD]
        C = np.zeros((2, nk + 1))
        C[0, keep.index(s.n - 1)] = 1.0          # phi_td
        C[1, keep.index(s.iw_td)] = 1.0          # w_td
        Q = np.zeros((nk + 1, nk + 1))
        for i in range(s.n):
            Q[keep.index(s.n + i), keep.index(s.n + i)] = q_x * h / 1e-2
        Q[nk, nk] = q_d * h / 1e-2               # the noise per step scales with the step (given for 10 ms)
        Q += self.r_tau * np.outer(B, B)         # noise on the measured torque enters like the torque itself
        R = np.diag([r_phi, r_w])
        P = solve_discrete_are(A.T, C.T, Q, R)
        L = P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
        if len(self._designs) > 8:
            self._designs.clear()
        d = self._designs[h] = (A, B, C, L)
        return d

    def _correct(self, phi_td, w_td):
        return self.z + self.L @ (np.array([phi_td, w_td]) - self.C @ self.z)

    def peek(self, phi_td, w_td):
        """Bit-speed estimate [rad/s] at this point, from the measured top-drive angle [rad] and speed [rad/s]."""
        return float(self._correct(phi_td, w_td)[self.i_wbit])

    def update(self, phi_td, w_td, tau_td, h=None):
        """Take the measurements at t_k and the torque tau_td [N m] held over the next step of h [s] (default:
        the design step); predict t_k+1."""
        if h is not None and h != self.h:
            self.h = float(h)
            self.A, self.B, self.C, self.L = self.design(self.h)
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


class NoisySurface:
    """An observer fed through noisy surface sensors: Gaussian noise ``sigma_w`` [rad/s] on w_td and
    ``sigma_tau`` [N m] on tau_td (seeded like ``sensing.Sensor``: seed and seed + 1), every step. The angle
    phi_td is taken as an encoder's, exact. ``peek``/``update`` like :class:`BitSpeedObserver`."""

    def __init__(self, observer, sigma_w=0.0, sigma_tau=0.0, seed=0):
        from .sensing import Sensor
        self.obs = observer
        self.s_w, self.s_tau = Sensor(sigma=sigma_w, seed=seed), Sensor(sigma=sigma_tau, seed=seed + 1)
        self.k = 0

    def peek(self, phi_td, w_td):
        return self.obs.peek(phi_td, self.s_w.peek(self.k, w_td))

    def update(self, phi_td, w_td, tau_td, h=None):
        w, tau = self.s_w.commit(self.k, w_td), self.s_tau.commit(self.k, tau_td)
        self.k += 1
        return self.obs.update(phi_td, w, tau, h)
