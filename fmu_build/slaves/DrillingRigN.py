"""DrillingRigN: the DrillingRig with a non-uniform string and a choice of initial state (issue 13).

The same plant as DrillingRig (top-drive DC motor and speed loop, n-DOF string, bit J1 with bit-rock friction and
the J1 motor; stiff-fit integrator; the same inputs, outputs and parameters), plus indexed scalar parameters
J_el[1] ... J_el[100] (inertia of each DOF, bit first), k_el[1] ... and b_el[1] ... (stiffness and damping of each
element), all 0 (default): the uniform string of the scalar parameters; and ``start`` = 'rest' or 'slip'
(turning at w_ref in steady slip with the string pre-twisted; fmu_build/physics/initial.py). A separate FMU
because the 301 extra variables crash ecos's proxyfmu host with DrillingRig in an SSP (free(): invalid pointer;
tests/test_ssp.py); DrillingRig stays as it was.
"""
from fmu_build.slaves.DrillingRig import DrillingRig
from fmu_build.slaves.plant import element_parameters


class DrillingRigN(DrillingRig):
    DESCRIPTION = ("Sampaio & Weber drilling rig with a non-uniform string (J_el[i], k_el[i], b_el[i]) and a "
                   "steady-slip start option; otherwise DrillingRig")
    VARIABLES = DrillingRig.VARIABLES + tuple(element_parameters())
