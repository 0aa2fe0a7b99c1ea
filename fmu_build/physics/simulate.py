"""Physics-level simulation of the closed-loop rig with the fast stepper (no FMI).

The PI speed controller is inside the stepper's linear system (continuous, like the reference); the J1 torque
controller is sampled at the communication step ``h`` (its command is held over the step).
"""
from __future__ import annotations

import math

import numpy as np

from .controllers import bit_motor_voltage
from .integrator import Stepper, U_TAU_EXT, U_V_BM, U_W_REF
from .params import RigParams

__all__ = ["simulate", "SIGNALS"]

SIGNALS = ("w_bit", "w_td", "phi_bit", "phi_td", "twist", "i_td", "i_bm", "tau_td", "tau_bm", "tau_fric",
           "v_td", "stuck")


def simulate(p: RigParams, stop_time, h=1e-3, bit=None, friction="sampaio_weber", h_max=1e-3, every=1,
             start=None):
    """Run from rest (or from ``start``) to ``stop_time`` [s] at communication step ``h`` [s]; dict of arrays.

    ``bit``: a controller with ``command(t, w_bit, w_td) -> tau`` [N m] (see controllers), or None.
    ``start``: (k0, stepper_state) to continue from step k0 (time k0 * h) with a saved stepper state.
    Results are recorded every ``every`` steps. Time is k * h from an integer counter.
    The returned dict also holds ``"_final"``: (k_end, stepper_state) to continue from.
    """
    nsteps = int(round(stop_time / h))
    if not math.isclose(nsteps * h, stop_time, rel_tol=1e-9):
        raise ValueError(f"stop_time {stop_time} s is not a whole multiple of the step {h} s")
    st = Stepper(p, with_pi=True, friction=friction, h_max=min(h_max, h))
    st.u[U_W_REF] = p.w_ref
    k0 = 0
    if start is not None:
        k0, state = start
        st.set_state(state)
    nrec = (nsteps - k0) // every + 1
    rec = {k: np.empty(nrec) for k in ("time", *SIGNALS, "tau_cmd")}
    j = 0
    tau = 0.0
    for k in range(k0, nsteps + 1):
        t = k * h
        o = st.outputs()
        if bit is not None:
            tau = bit.command(t, o["w_bit"], o["w_td"])
        if p.bm_model == "dc":
            st.u[U_V_BM] = bit_motor_voltage(p, tau) if tau else 0.0
        else:
            st.u[U_TAU_EXT] = tau
        if (k - k0) % every == 0:
            o = st.outputs()
            rec["time"][j] = t
            for s in SIGNALS:
                rec[s][j] = o[s]
            rec["tau_cmd"][j] = tau
            j += 1
        if k < nsteps:
            st.step(h)
    out = {k: v[:j] for k, v in rec.items()}
    out["_final"] = (nsteps, st.get_state())
    return out
