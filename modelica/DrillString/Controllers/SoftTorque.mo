within DrillString.Controllers;
block SoftTorque "SoftTorque (Javanmardi and Gaspard 1992): the stiff PI with the speed command lowered by the high-passed motor torque over Z, from t_on"
  import SI = Modelica.Units.SI;
  extends TopDrive(torque_gain=1/Z);
  parameter Real Z(unit="N.m.s/rad") "Torsional impedance the correction is tuned to (torque_gain = 1 / Z)";
equation
  tau_f = tau_m;
  annotation (Documentation(info="<html><p>soft_torque of fmu_build/physics/topdrive.py: w_corr = torque_gain
HP(tau_m) with torque_gain = 1 / Z and f_hp = f_s / 3 (set f_hp), on the stiff PI's gains. The Python filter is
the same filter discretised exactly for a signal held over the communication step; see docs/modelica.md.</p></html>"));
end SoftTorque;
