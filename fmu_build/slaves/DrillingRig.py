"""DrillingRig: the whole plant of Sampaio & Weber in one FMU.

Top-drive DC motor (Eq. 1-2) -> n-DOF lumped string (Eq. 3-6) -> bit inertia J1 with bit-rock friction
(Eq. 7-8, or Karnopp) and the J1 DC motor (or an ideal torque source). Integrated inside with the stiff-fit
stepper (exact propagation of the linear part, implicit friction at J1) for any communication step.

Inputs: v_td, v_bm [V], tau_ext [N m], N_f [N], w_ref [rad/s]. Outputs depend on no input directly.
With ``speed_loop = true`` (default) the top drive's PI speed loop (kp, ki, v_max; clamping anti-windup) runs
inside, continuous like a drive's own fast loop: v_td is then ignored and w_ref is the set-point, and the FMU
alone runs the paper's baseline. With ``speed_loop = false`` an external SpeedController drives v_td; a
sampled speed loop with the paper's gains needs a communication step <= 1 ms (docs/coupling.md).
"""
from fmu_build.physics.integrator import U_TAU_EXT, U_V_BM, U_V_TD, U_W_REF
from fmu_build.slaves.base import Var
from fmu_build.physics.params import FRICTION_PARAMETERS, MOTOR_PARAMETERS, STRING_PARAMETERS
from fmu_build.slaves.plant import PAPER, PlantSlave, kinematic_outputs, plant_parameters, state_output


class DrillingRig(PlantSlave):
    DESCRIPTION = ("Sampaio & Weber drilling rig: top-drive DC motor, n-DOF torsional string, bit J1 with "
                   "bit-rock friction (Eq. 7-8) and a J1 DC motor; stiff-fit integrator inside")
    PARAMS = STRING_PARAMETERS + MOTOR_PARAMETERS + FRICTION_PARAMETERS
    VARIABLES = (
        Var("v_td", "input", 0.0, "V", "top-drive armature voltage (speed_loop false)"),
        Var("v_bm", "input", 0.0, "V", "J1 motor armature voltage (bm_model 'dc')"),
        Var("tau_ext", "input", 0.0, "N.m", "ideal external torque on J1, positive accelerates the bit"),
        Var("N_f", "input", float(PAPER.N_f), "N", "normal force on the bit (weight on bit)", rule=("ge", 0)),
        Var("w_ref", "input", float(PAPER.w_ref), "rad/s", "top-drive speed set-point (speed_loop true)"),
        *kinematic_outputs(),
        state_output("i_td", "A", "top-drive armature current"),
        state_output("i_bm", "A", "J1 motor armature current"),
        state_output("tau_td", "N.m", "top-drive motor torque k_t i_td"),
        state_output("tau_bm", "N.m", "torque of the J1 motor on J1 (k_t i_bm + tau_ext)"),
        *plant_parameters(STRING_PARAMETERS + MOTOR_PARAMETERS + FRICTION_PARAMETERS),
        Var("bm_model", "parameter", PAPER.bm_model, "", "J1 motor: 'dc' (DC motor driven by v_bm) or 'ideal' "
          "(none; use tau_ext)", rule=("in", ("dc", "ideal"))),
        Var("speed_loop", "parameter", True, "", "true: the top-drive PI speed loop runs inside (set-point "
          "w_ref, v_td ignored), so the FMU alone runs the paper's baseline; false: v_td drives the top-drive "
          "motor (an external SpeedController)"),
        Var("kp", "parameter", float(PAPER.kp), "V.s/rad", "internal speed loop: proportional gain", rule=("ge", 0)),
        Var("ki", "parameter", float(PAPER.ki), "V/rad", "internal speed loop: integral gain", rule=("ge", 0)),
        Var("v_max", "parameter", float(PAPER.v_max), "V", "internal speed loop: voltage limit", rule=("gt", 0)),
    )

    def rig_params(self):
        return super().rig_params(bm_model=self.bm_model, kp=self.kp, ki=self.ki, v_max=self.v_max)

    def stepper_options(self):
        return {"with_pi": bool(self.speed_loop)}

    def apply_inputs(self, st):
        st.u[U_V_TD] = self.v_td
        st.u[U_V_BM] = self.v_bm
        st.u[U_TAU_EXT] = self.tau_ext
        st.u[U_W_REF] = self.w_ref
