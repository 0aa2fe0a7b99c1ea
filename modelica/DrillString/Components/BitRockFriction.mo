within DrillString.Components;
model BitRockFriction "Bit-rock friction of Eq. 7-8: static + Coulomb + Stribeck + viscous, linear below w_th"
  import SI = Modelica.Units.SI;
  parameter Real mu_brk "Breakaway friction coefficient (1)";
  parameter Real mu_c "Coulomb friction coefficient (1)";
  parameter SI.Length r_eff "Effective contact radius";
  parameter Real c_v(unit="s/rad") "Stribeck decay";
  parameter SI.RotationalDampingConstant f_visc "Viscous friction coefficient";
  parameter SI.AngularVelocity w_th "Threshold speed of Eq. 8";
  Modelica.Blocks.Interfaces.RealInput N_f(unit="N") "Normal force on the bit" annotation (Placement(transformation(extent={{-20,-20},{20,20}}, rotation=-90, origin={0,120})));
  Modelica.Mechanics.Rotational.Interfaces.Flange_a flange "The bit" annotation (Placement(transformation(extent={{-110,-10},{-90,10}})));
  SI.AngularVelocity w "Bit speed";
  SI.Torque tau_brk "Breakaway torque mu_brk N_f r_eff";
  SI.Torque tau_c "Coulomb torque mu_c N_f r_eff";
  SI.Torque tau_fric "Friction torque T_r (acts on the bit as -tau_fric)";
equation
  w = der(flange.phi);
  tau_brk = mu_brk*N_f*r_eff;
  tau_c = mu_c*N_f*r_eff;
  tau_fric = if abs(w) >= w_th then (tau_c + (tau_brk - tau_c)*exp(-c_v*abs(w)))*sign(w) + f_visc*w
             else w*(f_visc*w_th + tau_c + (tau_brk - tau_c)*exp(-c_v*w_th))/w_th;
  flange.tau = tau_fric;
  annotation (Documentation(info="<html><p>Eq. 7 for |w| &gt;= w_th, Eq. 8 below it.</p></html>"));
end BitRockFriction;
