"""DCMotor: a permanent-magnet DC motor, electrical part of Eq. 2 and the air-gap torque (Table 1 constants).

    L di/dt = v - R i - k_e w,      tau = k_t i

Inputs: v [V] armature voltage, w [rad/s] speed of the shaft it drives (from the mechanics FMU). Outputs: tau
[N m], i [A]: functions of the current state only (no feedthrough). The rotor inertia and bearing damping
belong to the shaft it drives (the DrillString's top DOF, or J1). Integrated exactly over each step with v and w
held. Used twice in the component system: top drive and J1 motor.
"""
from fmu_build.physics import dc_motor
from fmu_build.physics.params import PARAMETER_SETS
from fmu_build.slaves.base import SlaveBase, Var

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
    )

    def setup(self):
        self._i = float(self.i_start)
        self._publish()

    def step(self, t, h):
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
