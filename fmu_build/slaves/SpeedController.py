"""SpeedController: discrete PI on the armature voltage, with output limits and clamping anti-windup.

    e = u_s - u_m,   y = clamp(kp e + x_i, y_min, y_max),   x_i += ki e h  (frozen while y is at a limit
                                                                           and e drives it further)

Inputs: u_s [rad/s] set-point, u_m [rad/s] measured speed. Output y [V]: direct feedthrough of u_s and u_m
(declared in the model structure).
"""
from fmu_build.physics.controllers import PI
from fmu_build.physics.params import PARAMETER_SETS
from fmu_build.slaves.base import SlaveBase, Var

PAPER = PARAMETER_SETS["paper"]


class SpeedController(SlaveBase):
    DESCRIPTION = "PI speed controller with voltage limits and clamping anti-windup (top drive of the rig)"
    VARIABLES = (
        Var("u_s", "input", float(PAPER.w_ref), "rad/s", "speed set-point"),
        Var("u_m", "input", 0.0, "rad/s", "measured speed"),
        Var("y", "output", 0.0, "V", "armature voltage command", depends=("u_s", "u_m"), extra={"getter": "output"}),
        Var("kp", "parameter", float(PAPER.kp), "V.s/rad", "proportional gain", variability="tunable", rule=("ge", 0)),
        Var("ki", "parameter", float(PAPER.ki), "V/rad", "integral gain", variability="tunable", rule=("ge", 0)),
        Var("y_max", "parameter", float(PAPER.v_max), "V", "upper output limit"),
        Var("y_min", "parameter", -float(PAPER.v_max), "V", "lower output limit"),
        Var("x_start", "parameter", 0.0, "V", "integral part at the start"),
    )

    def setup(self):
        if not self.y_max > self.y_min:
            raise ValueError(f"y_max must be > y_min, got y_max = {self.y_max!r} V, y_min = {self.y_min!r} V")
        self.pi = PI(self.kp, self.ki, self.y_max, self.y_min)
        self.pi.x_i = float(self.x_start)

    def output(self):
        if not self._ready:
            return min(max(self.kp * (self.u_s - self.u_m) + self.x_start, self.y_min), self.y_max)
        self.pi.kp, self.pi.ki = self.kp, self.ki
        return self.pi.output(self.u_s, self.u_m)

    def step(self, t, h):
        self.pi.kp, self.pi.ki = self.kp, self.ki
        self.pi.update(self.u_s, self.u_m, h)

    def internal_state(self):
        return {"x_i": self.pi.x_i}

    def set_internal_state(self, s):
        self.pi.x_i = s["x_i"]
