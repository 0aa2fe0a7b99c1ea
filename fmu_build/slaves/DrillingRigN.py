"""DrillingRigN: the DrillingRig with a non-uniform string and a choice of initial state (issue 13).

The same plant as DrillingRig (top-drive DC motor and speed loop, n-DOF string, bit J1 with bit-rock friction and
the J1 motor; stiff-fit integrator; the same inputs, outputs and parameters), plus indexed scalar parameters
J_el[1] ... J_el[100] (inertia of each DOF, bit first), k_el[1] ... and b_el[1] ... (stiffness and damping of each
element), all 0 (default): the uniform string of the scalar parameters; and ``start`` = 'rest' or 'slip'
(turning at w_ref in steady slip with the string pre-twisted; fmu_build/physics/initial.py). A separate FMU
because the 301 extra variables crash ecos's proxyfmu host with DrillingRig in an SSP (free(): invalid pointer;
tests/test_ssp.py); DrillingRig stays as it was.
"""
from fmu_build.physics.integrator import U_TAU_EXT, U_V_BM, U_V_TD, U_W_REF
from fmu_build.slaves import DrillingRig as _rig
from fmu_build.slaves.plant import PlantSlave, element_parameters


class DrillingRigN(PlantSlave):
    DESCRIPTION = ("Sampaio & Weber drilling rig with a non-uniform string (J_el[i], k_el[i], b_el[i]) and a "
                   "steady-slip start option; otherwise DrillingRig")
    PARAMS = _rig.DrillingRig.PARAMS
    VARIABLES = _rig.DrillingRig.VARIABLES + tuple(element_parameters())

    def rig_params(self):
        return PlantSlave.rig_params(self, bm_model=self.bm_model, kp=self.kp, ki=self.ki, v_max=self.v_max)

    def stepper_options(self):
        return {"with_pi": bool(self.speed_loop)}

    def apply_inputs(self, st):
        st.u[U_V_TD] = self.v_td
        st.u[U_V_BM] = self.v_bm
        st.u[U_TAU_EXT] = self.tau_ext
        st.u[U_W_REF] = self.w_ref
