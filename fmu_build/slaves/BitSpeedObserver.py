"""BitSpeedObserver: the bit speed estimated from surface measurements by a steady-state Kalman filter on the
linear chain model (fmu_build/physics/estimation.py).

    x^_k|k = x^_k|k-1 + L ([phi_td, w_td]_k - C x^_k|k-1),   x^_k+1|k = A x^_k|k + B tau_td,k

x = the chain's angles and speeds (and the J1 motor current) plus the unknown bit torque (random walk). Inputs:
phi_td [rad], w_td [rad/s] and tau_td [N m] measured at the top drive. Output w_bit_hat [rad/s]: direct
feedthrough of phi_td and w_td. The filter is designed for the step ``h`` and redesigned for any other step a
host takes (the gain follows the step; the estimate at a point uses the gain of the last step).
"""
from fmu_build.physics.estimation import BitSpeedObserver as _Obs
from fmu_build.physics.params import MOTOR_PARAMETERS, STRING_PARAMETERS
from fmu_build.slaves.base import SlaveBase, Var
from fmu_build.slaves.plant import PAPER, plant_parameters

_DEP = ("phi_td", "w_td")
_MODEL = STRING_PARAMETERS + MOTOR_PARAMETERS


class BitSpeedObserver(SlaveBase):
    DESCRIPTION = "Bit-speed estimate from top-drive angle, speed and torque (Kalman filter on the chain model)"
    VARIABLES = (
        Var("phi_td", "input", 0.0, "rad", "measured top-drive angle"),
        Var("w_td", "input", 0.0, "rad/s", "measured top-drive speed"),
        Var("tau_td", "input", 0.0, "N.m", "measured top-drive motor torque"),
        Var("w_bit_hat", "output", 0.0, "rad/s", "estimated bit (J1) speed", depends=_DEP,
          extra={"getter": "out_w_bit_hat"}),
        Var("tau_bit_hat", "output", 0.0, "N.m", "estimated torque on the bit from outside the model (friction "
          "and J1 motor), positive accelerates it", depends=_DEP, extra={"getter": "out_tau_bit_hat"}),
        *[v for v in plant_parameters(_MODEL) if v.name not in ("friction", "h_max")],
        Var("bm_model", "parameter", PAPER.bm_model, "", "J1 motor in the model: 'dc' or 'ideal'",
          rule=("in", ("dc", "ideal"))),
        Var("h", "parameter", 1e-2, "s", "step the filter is first designed for (the communication step)",
          rule=("gt", 0)),
        Var("q_d", "parameter", 0.0, "", "process noise of the bit torque per 10 ms [N2 m2]; 0: (0.023 T_brk)^2 "
          "of the paper set", rule=("ge", 0)),
        Var("r_w", "parameter", 1e-6, "", "noise variance of the speed measurement [(rad/s)2]", rule=("gt", 0)),
    )

    def setup(self):
        vals = {k: getattr(self, k) for k in _MODEL}
        p = PAPER.with_(n=int(self.n), bm_model=self.bm_model, **vals)
        self.obs = _Obs(p, self.h, q_d=self.q_d or None, r_w=self.r_w)
        self._zc = None

    def _corrected(self):
        if self._zc is None:
            self._zc = self.obs._correct(self.phi_td, self.w_td)
        return self._zc

    def set_real(self, vrs, values):
        self._zc = None
        super().set_real(vrs, values)

    def out_w_bit_hat(self):
        return float(self._corrected()[self.obs.i_wbit]) if self._ready else 0.0

    def out_tau_bit_hat(self):
        return float(self._corrected()[-1]) if self._ready else 0.0

    def step(self, t, h):
        self.obs.update(self.phi_td, self.w_td, self.tau_td, h)
        self._zc = None

    def internal_state(self):
        return {"z": self.obs.get_state()}

    def set_internal_state(self, s):
        self.obs.set_state(s["z"])
        self._zc = None
