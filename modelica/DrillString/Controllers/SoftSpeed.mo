within DrillString.Controllers;
block SoftSpeed "SoftSpeed (Kyllingstad and Nessjoen 2009): a PI tuned to the string, K_p = a Z, K_i = J_td (2 pi f_s)^2, from t_on"
  import SI = Modelica.Units.SI;
  extends TopDrive(final K_p=kp_over_Z*Z, final K_i=K_i_rule, final torque_gain=0);
  parameter Real Z(unit="N.m.s/rad") "Torsional impedance the PI is tuned to";
  parameter Real kp_over_Z(unit="1") = 1 "K_p / Z";
  parameter SI.Inertia J_td "Top-drive rotor inertia";
  parameter SI.Frequency f_s "Stick-slip frequency";
  final parameter Real K_i_rule(unit="N.m/rad") = J_td*(2*Modelica.Constants.pi*f_s)^2 "The tuning rule's integral gain";
equation
  tau_f = tau_m;
  annotation (Documentation(info="<html><p>soft_speed of fmu_build/physics/topdrive.py: the speed PI with
K_p = kp_over_Z Z and K_i = J_td (2 pi f_s)^2 from t_on (the stiff PI K_p0, K_i0 before), no correction.</p></html>"));
end SoftSpeed;
