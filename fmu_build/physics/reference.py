"""The independent reference: the rig's equations written plainly as an ODE and integrated by a general stiff
solver (scipy ``solve_ivp``, LSODA by default, with an analytic Jacobian), restarted at every instant where an
input switches.

It shares the parameter set and the friction law's torque function with the fast stepper, nothing else: the
right-hand side is written element by element here, not from ``chain.py`` matrices, so that each implementation
checks the other. The PI speed controller is continuous here (integral state, clamping anti-windup).

State: y = [phi (n), w (n), i_td, i_bm, x_pi]   (DOF 0 = bit J1, DOF n-1 = top drive)
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from .friction import make_friction
from .params import RigParams

__all__ = ["ReferenceRig", "reference_simulate"]


class ReferenceRig:
    """Plain ODE form of the closed-loop rig (PI on the top drive, J1 motor voltage and ideal torque inputs)."""

    def __init__(self, p: RigParams, friction: str = "sampaio_weber"):
        self.p = p
        self.n = p.n
        self.J = np.asarray(p.inertias(), float)
        self.k = np.asarray(p.stiffnesses(), float)
        self.b = np.asarray(p.dampings(), float)
        self.law = make_friction(friction, p.c_v, p.f_visc, p.w_th)
        if friction != "sampaio_weber":
            raise ValueError("the reference solver integrates the smooth law 'sampaio_weber' only; the Karnopp "
                             "law is set-valued and is compared by features")
        self.v_bm = 0.0
        self.tau_ext = 0.0
        self.w_ref = p.w_ref
        self.N_f = p.N_f

    def _pi(self, w_td, x_pi):
        p = self.p
        v = p.kp * (self.w_ref - w_td) + x_pi
        if v > p.v_max:
            return p.v_max, 0.0, 1
        if v < -p.v_max:
            return -p.v_max, 0.0, -1
        return v, p.ki * (self.w_ref - w_td), 0

    def rhs(self, t, y):
        p, n = self.p, self.n
        phi, w = y[:n], y[n:2 * n]
        i_td, i_bm, x_pi = y[2 * n], y[2 * n + 1], y[2 * n + 2]
        # element torques: element e joins DOF e and e+1; torque on DOF e is +(k dphi + b dw), on e+1 it is -
        tel = self.k * (phi[1:] - phi[:-1]) + self.b * (w[1:] - w[:-1])
        tau = np.zeros(n)
        tau[:-1] += tel
        tau[1:] -= tel
        v_td, dx_pi, _ = self._pi(w[-1], x_pi)
        tau[-1] += p.k_t * i_td - p.b_td * w[-1]
        tau_brk = p.mu_brk * self.N_f * p.r_eff
        tau_c = p.mu_c * self.N_f * p.r_eff
        tau[0] += -self.law.torque(w[0], tau_brk, tau_c) + self.tau_ext
        di_bm = 0.0
        if p.bm_model == "dc":
            tau[0] += p.k_t * i_bm
            di_bm = (self.v_bm - p.R_arm * i_bm - p.k_e * w[0]) / p.L_arm
        dy = np.empty_like(y)
        dy[:n] = w
        dy[n:2 * n] = tau / self.J
        dy[2 * n] = (v_td - p.R_arm * i_td - p.k_e * w[-1]) / p.L_arm
        dy[2 * n + 1] = di_bm
        dy[2 * n + 2] = dx_pi
        return dy

    def jac(self, t, y):
        p, n = self.p, self.n
        N = 2 * n + 3
        Jm = np.zeros((N, N))
        Jm[np.arange(n), n + np.arange(n)] = 1.0
        for e in range(n - 1):
            for (a, c) in ((e, e + 1),):
                for dof, s in ((a, 1.0), (c, -1.0)):
                    # d tau[dof] / d phi[a] and phi[c]
                    Jm[n + dof, a] += -s * self.k[e] / self.J[dof]
                    Jm[n + dof, c] += s * self.k[e] / self.J[dof]
                    Jm[n + dof, n + a] += -s * self.b[e] / self.J[dof]
                    Jm[n + dof, n + c] += s * self.b[e] / self.J[dof]
        Jm[2 * n - 1, 2 * n] += p.k_t / self.J[-1]
        Jm[2 * n - 1, 2 * n - 1] += -p.b_td / self.J[-1]
        tau_brk = p.mu_brk * self.N_f * p.r_eff
        tau_c = p.mu_c * self.N_f * p.r_eff
        Jm[n, n] += -self.law.slope(y[n], tau_brk, tau_c) / self.J[0]
        _, _, mode = self._pi(y[2 * n - 1], y[2 * n + 2])
        Jm[2 * n, 2 * n] = -p.R_arm / p.L_arm
        Jm[2 * n, 2 * n - 1] = -p.k_e / p.L_arm
        if mode == 0:
            Jm[2 * n, 2 * n - 1] += -p.kp / p.L_arm
            Jm[2 * n, 2 * n + 2] = 1 / p.L_arm
            Jm[2 * n + 2, 2 * n - 1] = -p.ki
        if p.bm_model == "dc":
            Jm[n, 2 * n + 1] += p.k_t / self.J[0]
            Jm[2 * n + 1, 2 * n + 1] = -p.R_arm / p.L_arm
            Jm[2 * n + 1, n] = -p.k_e / p.L_arm
        return Jm


def reference_simulate(p: RigParams, t_end, t_out, bit_windows=(), rtol=1e-10, atol=None, method="LSODA"):
    """Integrate the closed-loop rig from rest to ``t_end`` [s]; return dict of arrays sampled at ``t_out``.

    ``bit_windows``: sequence of (t_on, t_off, tau) [s, s, N m], the J1 torque command during [t_on, t_off)
    (MSL sign: positive accelerates the bit in the drilling direction). With the DC J1 motor the command becomes
    the voltage R tau / k_t + k_e w_ref (see ``controllers.bit_motor_voltage``); with the ideal source, a torque.
    """
    from .controllers import bit_motor_voltage
    rig = ReferenceRig(p)
    n = p.n
    y = np.zeros(2 * n + 3)
    t_out = np.asarray(t_out, float)
    switch = sorted({0.0, float(t_end), *[t for w in bit_windows for t in w[:2] if 0 < t < t_end]})
    if atol is None:
        # scaled per kind of state: angles/speeds ~1, currents ~10 A, electrical and PI ~10 V
        atol = rtol * np.r_[np.full(n, 1.0), np.full(n, 1.0), 10.0, 10.0, 10.0]
    out = np.empty((t_out.size, y.size))
    stats = {"nfev": 0, "njev": 0, "segments": 0}
    for t0, t1 in zip(switch[:-1], switch[1:]):
        tau = 0.0
        for (a, b, lvl) in bit_windows:
            if a <= t0 < b:
                tau = lvl
        if p.bm_model == "dc":
            rig.v_bm, rig.tau_ext = (bit_motor_voltage(p, tau) if tau else 0.0), 0.0
        else:
            rig.v_bm, rig.tau_ext = 0.0, tau
        sel = (t_out >= t0) & ((t_out < t1) | ((t1 == switch[-1]) & (t_out <= t1)))
        t_eval = t_out[sel]
        if not (t_eval.size and t_eval[-1] == t1):
            t_eval = np.r_[t_eval, t1]
        sol = solve_ivp(rig.rhs, (t0, t1), y, method=method, jac=rig.jac, rtol=rtol, atol=atol, t_eval=t_eval)
        if not sol.success:
            raise RuntimeError(f"reference solver failed on [{t0}, {t1}] s: {sol.message}")
        out[sel] = sol.y[:, :sel.sum()].T
        y = sol.y[:, -1]
        stats["nfev"] += sol.nfev
        stats["njev"] += sol.njev
        stats["segments"] += 1
    sig = _signals(p, rig, t_out, out)
    cmd = np.zeros_like(t_out)
    for (a, b, lvl) in bit_windows:
        cmd[(t_out >= a) & (t_out < b)] = lvl
    sig["tau_cmd"] = cmd
    sig["tau_bm"] = p.k_t * sig["i_bm"] if p.bm_model == "dc" else cmd.copy()
    return sig, stats


def _signals(p, rig, t, Y):
    n = p.n
    w_bit, w_td = Y[:, n], Y[:, 2 * n - 1]
    tau_brk = p.mu_brk * p.N_f * p.r_eff
    tau_c = p.mu_c * p.N_f * p.r_eff
    return {
        "time": t, "phi_bit": Y[:, 0], "phi_td": Y[:, n - 1], "w_bit": w_bit, "w_td": w_td,
        "twist": Y[:, n - 1] - Y[:, 0], "i_td": Y[:, 2 * n], "i_bm": Y[:, 2 * n + 1],
        "tau_td": p.k_t * Y[:, 2 * n],
        "tau_fric": np.array([rig.law.torque(w, tau_brk, tau_c) for w in w_bit]),
    }
