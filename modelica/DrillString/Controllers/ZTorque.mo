within DrillString.Controllers;
block ZTorque "Z-Torque (Dwars 2015): the stiff PI with the speed command lowered by the high-passed string torque estimate tau_m - J_td a_m over 4 Z, from t_on"
  import SI = Modelica.Units.SI;
  extends TopDrive(torque_gain=0.25/Z, f_hp=0.05);
  parameter Real Z(unit="N.m.s/rad") "Torsional impedance the correction is tuned to (torque_gain = 0.25 / Z)";
  parameter SI.Inertia J_td "Top-drive rotor inertia";
  Modelica.Blocks.Interfaces.RealInput a_m(unit="rad/s2") "Measured top-drive acceleration" annotation (Placement(transformation(extent={{-20,-20},{20,20}}, rotation=90, origin={-60,-120})));
equation
  tau_f = tau_m - J_td*a_m;
  annotation (Documentation(info="<html><p>z_torque of fmu_build/physics/topdrive.py: w_corr = torque_gain
HP(tau_m - J_td a_m), the string torque estimate (the Python: a backward difference of the speed over the
communication step), torque_gain = 0.25 / Z and f_hp = 0.05 Hz by default, on the stiff PI's gains.</p></html>"));
end ZTorque;
