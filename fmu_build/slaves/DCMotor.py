"""DCMotor: a permanent-magnet DC motor, electrical part of Eq. 2 and the air-gap torque (Table 1 constants).

    L di/dt = v - R i - k_e w,      tau = k_t i

Inputs: v [V] armature voltage, w [rad/s] speed of the shaft it drives (from the mechanics FMU). Outputs: tau
[N m], i [A]: functions of the current state only (no feedthrough). The rotor inertia and bearing damping
belong to the shaft it drives (the DrillString's top DOF, or J1). Integrated exactly over each step with v and w
held. Used twice in the component system: top drive and J1 motor.

Input derivatives (canInterpolateInputs): a master may pass dv/dt and dw/dt with fmi2SetRealInputDerivatives
(order 1; drillsim's status adapter stores them in the locals der_v, der_w). The step then takes the inputs as
ramps v(t) = v_k + der_v (t - t_k), w likewise, and is still exact: with lam = R/L and u = v - k_e w,

    i(t_k + h) = i e^{-lam h} + (1 - e^{-lam h}) u_k / R + (h - (1 - e^{-lam h}) / lam) du / R

(the first-order-hold term is the integral of e^{-lam (h - s)} s ds / L). With both derivatives 0 the step is
the held-input one, bit for bit.
"""
import math

from fmu_build.physics import dc_motor
from fmu_build.physics.params import PARAMETER_SETS
from fmu_build.slaves.base import SlaveBase, Var, derivative_slot

PAPER = PARAMETER_SETS["paper"]


class DCMotor(SlaveBase):
    DESCRIPTION = "Permanent-magnet DC motor (electrical part and air-gap torque), Eq. 1-2 of Sampaio & Weber"
    VARIABLES = (
        Var("v", "input", 0.0, "V", "armature voltage"),
        Var("w", "input", 0.0, "rad/s", "rotor speed (of the driven shaft)"),
        Var("tau", "output", 0.0, "N.m", "air-gap torque k_t i on the driven shaft"),
        Var("i", "output", 0.0, "A", "armature current"),
        Var("L_arm", "parameter", float(PAPER.L_arm), "H", "armature inductance", rule=("gt", 0)),
        Var("R_arm", "parameter", float(PAPER.R_arm), "Ohm", "armature resistance", rule=("gt", 0)),
        Var("k_t", "parameter", float(PAPER.k_t), "N.m/A", "torque constant", rule=("gt", 0)),
        Var("k_e", "parameter", float(PAPER.k_e), "V.s/rad", "back-EMF constant", rule=("gt", 0)),
        Var("i_start", "parameter", 0.0, "A", "armature current at the start"),
        derivative_slot("v", "V/s", "exact: a first-order hold of the voltage"),
        derivative_slot("w", "rad/s2", "exact: a first-order hold of the back-EMF"),
    )

    def setup(self):
        self._i = float(self.i_start)
        self._publish()

    def step(self, t, h):
        if self.der_v or self.der_w:
            self._i = ramp_current(self._i, self.v, self.w, self.der_v, self.der_w, h, self.L_arm, self.R_arm,
                                   self.k_e)
        else:
            self._i = dc_motor.step_current(self._i, self.v, self.w, h, self.L_arm, self.R_arm, self.k_e)
        self._publish()

    def _publish(self):
        self.i = self._i
        self.tau = dc_motor.torque(self._i, self.k_t)

    def internal_state(self):
        return {"i": self._i}

    def set_internal_state(self, s):
        self._i = s["i"]
        self._publish()


def ramp_current(i, v, w, dv, dw, h, L, R, k_e):
    """Armature current [A] after h [s] with v and w ramping from v, w at slopes dv [V/s], dw [rad/s2]: exact
    solution of Eq. 2 (see the module docstring)."""
    lam = R / L
    one_minus_a = -math.expm1(-lam * h)
    return i * (1.0 - one_minus_a) + one_minus_a * (v - k_e * w) / R + (h - one_minus_a / lam) * (dv - k_e * dw) / R
