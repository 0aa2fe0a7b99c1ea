"""BitSpeedObserver: the bit speed estimated from surface measurements by a steady-state Kalman filter on the
linear chain model (fmu_build/physics/estimation.py).

    x^_k|k = x^_k|k-1 + L ([phi_td, w_td]_k - C x^_k|k-1),   x^_k+1|k = A x^_k|k + B tau_td,k

x = the chain's angles and speeds (and the J1 motor current) plus the unknown bit torque (random walk). Inputs:
phi_td [rad], w_td [rad/s] and tau_td [N m] measured at the top drive (optionally with seeded Gaussian noise
sigma_w, sigma_tau: a noisy surface sensor). A non-uniform string: the indexed J_el[i], k_el[i], b_el[i]. Output w_bit_hat [rad/s]: direct
feedthrough of phi_td and w_td. A step from t uses the measurement the output at t was computed from (so that a
Gauss-Seidel host, which sets the inputs to their t + h values before the step, gets the same filter as a Jacobi
one). The filter is designed for the step ``h`` and redesigned for any other step a
host takes (the gain follows the step; the estimate at a point uses the gain of the last step).
"""
from fmu_build.physics.estimation import BitSpeedObserver as _Obs, NoisySurface as _Noisy
from fmu_build.physics.params import MOTOR_PARAMETERS, STRING_PARAMETERS, ParameterError
from fmu_build.slaves.base import SlaveBase, Var
from fmu_build.slaves import plant as _plant
from fmu_build.slaves.plant import PAPER, element_parameters, plant_parameters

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
        Var("r_tau", "parameter", 0.0, "", "noise variance of the torque measurement [N2 m2]", rule=("ge", 0)),
        Var("sigma_w", "parameter", 0.0, "rad/s", "Gaussian noise added to w_td (a noisy surface sensor)",
          rule=("ge", 0)),
        Var("sigma_tau", "parameter", 0.0, "N.m", "Gaussian noise added to tau_td", rule=("ge", 0)),
        Var("seed", "parameter", 0, "1", "seed of the noise (w_td: seed, tau_td: seed + 1)", rule=("int_ge", 0)),
        *[v for v in element_parameters() if v.name != "start"],
    )

    _elements = _plant.PlantSlave._elements

    def setup(self):
        vals = {k: getattr(self, k) for k in _MODEL}
        try:
            p = PAPER.with_(n=int(self.n), bm_model=self.bm_model, **vals, **self._elements())
        except ParameterError as e:
            raise ValueError(str(e)) from None
        if not hasattr(self, "_t"):
            self._t = 0.0
        self._seen = None
        self.obs = _Noisy(_Obs(p, self.h, q_d=self.q_d or None, r_w=self.r_w, r_tau=self.r_tau), self.sigma_w, self.sigma_tau,
                          int(self.seed))
        self._zc = None

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._t = float(start_time)

    def _corrected(self):
        if self._zc is None:
            self._zc = self.obs.obs._correct(self.phi_td, self.obs.s_w.peek(self.obs.k, self.w_td))
            self._seen = (self._t, self.phi_td, self.w_td, self.tau_td)
        return self._zc

    def set_real(self, vrs, values):
        self._zc = None
        super().set_real(vrs, values)

    def out_w_bit_hat(self):
        return float(self._corrected()[self.obs.obs.i_wbit]) if self._ready else 0.0

    def out_tau_bit_hat(self):
        return float(self._corrected()[-1]) if self._ready else 0.0

    def step(self, t, h):
        y = (self.phi_td, self.w_td, self.tau_td)
        if self._seen is not None and abs(self._seen[0] - t) <= 1e-9 * max(1.0, abs(t)):
            y = self._seen[1:]      # the measurement the output at t was computed from (a Gauss-Seidel host
        self.obs.update(*y, h)      # sets the inputs again, to their values at t + h, before this step)
        self._t, self._seen, self._zc = t + h, None, None

    def internal_state(self):
        o = self.obs
        return {"z": o.obs.get_state(), "k": o.k, "h": o.obs.h, "s_w": o.s_w.get_state(), "s_tau": o.s_tau.get_state(),
                "t": self._t, "seen": self._seen}

    def set_internal_state(self, s):
        o = self.obs
        o.obs.set_state(s["z"])
        if s["h"] != o.obs.h:
            o.obs.h = s["h"]
            o.obs.A, o.obs.B, o.obs.C, o.obs.L = o.obs.design(s["h"])
        o.k = s["k"]
        o.s_w.set_state(s["s_w"])
        o.s_tau.set_state(s["s_tau"])
        self._t, self._seen, self._zc = s["t"], (tuple(s["seen"]) if s["seen"] else None), None
