within DrillString.Controllers;
partial block TopDrive "Top-drive speed PI on the motor torque with a speed-command correction, switched on at t_on, driving the armature voltage"
  import SI = Modelica.Units.SI;
  parameter Real K_p(unit="N.m.s/rad") "Proportional gain from t_on on";
  parameter Real K_i(unit="N.m/rad") "Integral gain from t_on on";
  parameter Real K_p0(unit="N.m.s/rad") "Proportional gain before t_on (the stiff PI: k_t (kp + k_e) / R_arm)";
  parameter Real K_i0(unit="N.m/rad") "Integral gain before t_on (the stiff PI: k_t ki / R_arm)";
  parameter SI.Time t_on = 0 "Switch-on time of the mitigation (before it: the stiff PI, no correction)";
  parameter SI.Resistance R_arm "Top-drive motor armature resistance";
  parameter SI.ElectricalTorqueConstant k_t "Top-drive motor torque constant";
  parameter Real k_e(unit="V.s/rad") "Top-drive motor back-EMF constant";
  parameter SI.Voltage v_max "Armature voltage limit";
  parameter Real torque_gain(unit="rad/(N.m.s)") = 0 "Gain from the high-passed torque signal tau_f to the speed-command correction (0: none)";
  parameter SI.Frequency f_hp = 0.05 "Corner frequency of the first-order high-pass filter of tau_f";
  Modelica.Blocks.Interfaces.RealInput u_s(unit="rad/s") "Speed set-point" annotation (Placement(transformation(extent={{-140,-20},{-100,20}})));
  Modelica.Blocks.Interfaces.RealInput u_m(unit="rad/s") "Measured top-drive speed" annotation (Placement(transformation(extent={{-20,-20},{20,20}}, rotation=90, origin={0,-120})));
  Modelica.Blocks.Interfaces.RealInput tau_m(unit="N.m") "Measured top-drive motor torque" annotation (Placement(transformation(extent={{-20,-20},{20,20}}, rotation=90, origin={60,-120})));
  Modelica.Blocks.Interfaces.RealOutput y(unit="V") "Armature voltage command" annotation (Placement(transformation(extent={{100,-10},{120,10}})));
  Boolean on "The mitigation is on (time >= t_on)";
  SI.Torque tau_f "Torque signal the correction high-passes (given by the extending block)";
  SI.Torque tau_lp(start=0, fixed=true) "Low-passed tau_f: the running high-pass output is tau_f - tau_lp";
  discrete SI.Torque hp_0(start=0, fixed=true) "The running high-pass output at t_on, whose free response is removed so that the filter starts at rest at t_on";
  SI.Torque tau_hp "High-passed tau_f, starting at rest at t_on";
  Real w_corr(unit="rad/s") "Speed-command correction (0 before t_on)";
  Real w_cmd(unit="rad/s") "Speed command u_s - w_corr";
  Real e(unit="rad/s") "Speed error w_cmd - u_m";
  SI.Torque x_i(start=0, fixed=true) "Integral part of the torque demand";
  discrete SI.Torque x_bump(start=0, fixed=true) "Integral step at t_on that keeps the torque demand continuous (bumpless switch)";
  SI.Torque tau_cmd "Motor torque demand";
  SI.Voltage v_unsat "Armature voltage before the limit";
equation
  on = time >= t_on;
  when time >= t_on then
    x_bump = (K_p0 - K_p)*(u_s - u_m);
    hp_0 = tau_f - tau_lp;
  end when;
  der(tau_lp) = 2*Modelica.Constants.pi*f_hp*(tau_f - tau_lp);
  tau_hp = tau_f - tau_lp - hp_0*exp(-2*Modelica.Constants.pi*f_hp*(time - t_on));
  w_corr = if on then torque_gain*tau_hp else 0;
  w_cmd = u_s - w_corr;
  e = w_cmd - u_m;
  tau_cmd = (if on then K_p else K_p0)*e + x_i + x_bump;
  v_unsat = R_arm*tau_cmd/k_t + k_e*u_m;
  y = min(max(v_unsat, -v_max), v_max);
  der(x_i) = if (v_unsat >= v_max and e > 0) or (v_unsat <= -v_max and e < 0) then 0 elseif on then K_i*e else K_i0*e;
  annotation (Documentation(info="<html><p>The TopDriveController of fmu_build/physics/topdrive.py in continuous
time: tau_cmd = K_p e + x_i with e = u_s - w_corr - u_m, v = clamp(R_arm tau_cmd / k_t + k_e u_m, -v_max, v_max);
the integral is frozen while the voltage is at its limit and the error drives it further. Before t_on the gains
are K_p0, K_i0 and w_corr = 0; at t_on the integral steps by (K_p0 - K_p) e so that the torque demand is
continuous. The speed command is lowered by w_corr = torque_gain HP(tau_f) from t_on, HP a first-order
high-pass with corner f_hp starting at rest at t_on (the free response of the running filter's state at t_on is
subtracted: exact for a linear filter). The extending blocks give tau_f and the tuning. With t_on = 0 no switch happens (a when clause does not fire
at initialization): x_bump = 0, where the Python steps its integral by (K_p0 - K_p) e at its first step; use
K_p0 = K_p, K_i0 = K_i (as StiffPI) for a controller on from the start. See docs/modelica.md.</p></html>"));
end TopDrive;
