"""Initial states of the rig: at rest (all zero), or rotating in steady slip with the string pre-twisted.

Steady slip at the set-point w_ref: every DOF turns at w_ref, so no damper and no inertia carries torque and
every element carries the same torque tau = T_r(w_ref) - k_t i_bm (the friction at the bit, plus the braking of
the J1 DC motor held at 0 V, i_bm = -k_e w_ref / R). Element e is twisted by tau / k_e (phi_0 = 0). The top-drive
motor gives tau + b_td w_ref: i_td = (tau + b_td w_ref) / k_t, v_td = R i_td + k_e w_ref, which the PI's
integral holds (x_pi = v_td, zero speed error). It is an equilibrium of the equations: the stick-slip grows
from it as from any unstable steady state.
"""
from __future__ import annotations

import numpy as np

__all__ = ["steady_slip", "START_STATES"]

START_STATES = ("rest", "slip")


def steady_slip(stepper, w=None):
    """Set ``stepper`` (an ``integrator.Stepper``) to steady slip at w [rad/s] (default: p.w_ref)."""
    s, p = stepper.sys, stepper.p
    w = p.w_ref if w is None else float(w)
    n = s.n
    tau_brk, tau_c = p.mu_brk * stepper.N_f * p.r_eff, p.mu_c * stepper.N_f * p.r_eff
    t_f = stepper.law.torque(w, tau_brk, tau_c)
    i_bm = -p.k_e * w / p.R_arm if p.bm_model == "dc" else 0.0
    tau = t_f - (p.k_t * i_bm if p.bm_model == "dc" else 0.0)
    x = np.zeros(s.nx)
    k = np.asarray(p.stiffnesses(), float)
    x[1:n] = np.cumsum(tau / k)
    x[n:2 * n] = w
    x[s.ii_bm] = i_bm
    if s.td_motor:
        i_td = (tau + p.b_td * w) / p.k_t
        v = p.R_arm * i_td + p.k_e * w
        if s.with_pi and abs(v) > p.v_max:
            raise ValueError(f"steady slip at {w:g} rad/s needs {v:g} V, above v_max = {p.v_max:g} V")
        x[s.ii_td] = i_td
        if s.with_pi:
            x[s.ix_pi] = v
    stepper.set_state((x, stepper.u.copy(), stepper.N_f, t_f))
    return tau
